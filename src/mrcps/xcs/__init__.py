"""XCS, the accuracy-based classifier system (Wilson 1995; Butz & Wilson 2002), on mrcps's matcher."""
