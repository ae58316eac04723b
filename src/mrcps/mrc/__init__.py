"""Multi-robot control (paper §III): tags, robot programs, commands, robots, the MRC system."""
