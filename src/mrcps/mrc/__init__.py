"""Multi-robot control (paper §III): tags, robot programs, commands, robots, the contradictory-command
check, the MRC system."""
