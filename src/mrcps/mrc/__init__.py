"""Multi-robot control (paper §III): tags, robot programs, commands, robots, the contradictory-command
check, the MRC system.

The public names are exported here (``from mrcps.mrc import MRCSystem, TagLayout``), each imported
from its module the first time it is used, so importing the package imports none of its modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mrcps._exports import lazy_exports

if TYPE_CHECKING:
    from mrcps.mrc.check import (
        CONTRADICTORY,
        CommandReader,
        Contradiction,
        command_reader,
        contradictory_productions,
        ownership_findings,
        program_command_reader,
    )
    from mrcps.mrc.commands import EXPERT_COMMANDS, Codebook, Command, RobotCommand
    from mrcps.mrc.config import (
        CONTROLLERS,
        SystemConfig,
        load_system,
        parse_system_tables,
        read_system_config,
        read_toml,
    )
    from mrcps.mrc.conflicts import EXECUTION_ORDER, PRECEDENCE, RESOLVERS, Conflict, conflicting, resolve
    from mrcps.mrc.interpret import Interpreter, default_codebook
    from mrcps.mrc.overflow import Overflow
    from mrcps.mrc.program import RobotProgram, load_program, parse_program
    from mrcps.mrc.records import MRCStepRecord, Recorder, RobotStep
    from mrcps.mrc.robot import Nothing, Outcome, Robot, RobotState, Surroundings
    from mrcps.mrc.system import MRCSystem, RobotSpec, refuse_unowned
    from mrcps.mrc.tags import (
        KIND_CODES,
        KINDS,
        SECONDARY,
        SECONDARY_BITS,
        SEGMENT_WRITERS,
        WRITERS,
        Decoded,
        Segment,
        TagLayout,
        writes,
    )

#: per module, the public names it defines
_EXPORTS: dict[str, tuple[str, ...]] = {
    "tags": (
        "KINDS",
        "KIND_CODES",
        "SECONDARY",
        "SECONDARY_BITS",
        "SEGMENT_WRITERS",
        "WRITERS",
        "Decoded",
        "Segment",
        "TagLayout",
        "writes",
    ),
    "program": ("RobotProgram", "load_program", "parse_program"),
    "commands": ("EXPERT_COMMANDS", "Codebook", "Command", "RobotCommand"),
    "config": ("CONTROLLERS", "SystemConfig", "load_system", "parse_system_tables", "read_system_config", "read_toml"),
    "conflicts": ("EXECUTION_ORDER", "PRECEDENCE", "RESOLVERS", "Conflict", "conflicting", "resolve"),
    "robot": ("Nothing", "Outcome", "Robot", "RobotState", "Surroundings"),
    "records": ("MRCStepRecord", "Recorder", "RobotStep"),
    "system": ("MRCSystem", "RobotSpec", "refuse_unowned"),
    "check": (
        "CONTRADICTORY",
        "CommandReader",
        "Contradiction",
        "command_reader",
        "contradictory_productions",
        "ownership_findings",
        "program_command_reader",
    ),
    "interpret": ("Interpreter", "default_codebook"),
    "overflow": ("Overflow",),
}

__all__ = [
    "CONTRADICTORY",
    "CONTROLLERS",
    "EXECUTION_ORDER",
    "EXPERT_COMMANDS",
    "KINDS",
    "KIND_CODES",
    "PRECEDENCE",
    "RESOLVERS",
    "SECONDARY",
    "SECONDARY_BITS",
    "SEGMENT_WRITERS",
    "WRITERS",
    "Codebook",
    "Command",
    "CommandReader",
    "Conflict",
    "Contradiction",
    "Decoded",
    "Interpreter",
    "MRCStepRecord",
    "MRCSystem",
    "Nothing",
    "Outcome",
    "Overflow",
    "Recorder",
    "Robot",
    "RobotCommand",
    "RobotProgram",
    "RobotSpec",
    "RobotState",
    "RobotStep",
    "Segment",
    "Surroundings",
    "SystemConfig",
    "TagLayout",
    "command_reader",
    "conflicting",
    "contradictory_productions",
    "default_codebook",
    "load_program",
    "load_system",
    "ownership_findings",
    "parse_program",
    "parse_system_tables",
    "program_command_reader",
    "read_system_config",
    "read_toml",
    "refuse_unowned",
    "resolve",
    "writes",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
