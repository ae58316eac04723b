"""The simulated MRC world (paper §III–V): arena, occupants, camera, locks, the loop, pictures."""
