"""mrcps: production systems for multi-robot control.

The engine of "Production Systems for Multi-Robot Control: A Tutorial": productions
``condition(s)/action`` over {0,1,*} matched in parallel against a message list of
at most ``m`` distinct ``n``-bit messages, rebuilt every step.

Example:
    >>> import mrcps
    >>> ps = mrcps.parse_rules("00011 / 10000\\n10000 / 10001\\n")
    >>> run = mrcps.ProductionSystem(ps).run(["00011"])
    >>> run.finish().end
    'halt'
"""

from mrcps.analysis.check import CheckReport, check_productions
from mrcps.analysis.cover import CoverResult, covers
from mrcps.analysis.passthrough import expand_passthrough
from mrcps.errors import ConfigError, FeedError, MessageError, MrcpsError, RuleSyntaxError, WidthError
from mrcps.matching import ArrayMatcher, HashMatcher, ReferenceMatcher, make_matcher
from mrcps.message_list import MessageList
from mrcps.production import Condition, Production, ProductionSet
from mrcps.rulefile import format_rules, load_rules, parse_rules
from mrcps.selection import POLICIES
from mrcps.system import ProductionSystem, Run
from mrcps.trace import EndRecord, StepRecord, write_jsonl
from mrcps.world import Feed, OutsideWorld, Silence

__version__ = "0.1.0"

__all__ = [
    "POLICIES",
    "ArrayMatcher",
    "CheckReport",
    "Condition",
    "ConfigError",
    "CoverResult",
    "EndRecord",
    "Feed",
    "FeedError",
    "HashMatcher",
    "MessageError",
    "MessageList",
    "MrcpsError",
    "OutsideWorld",
    "Production",
    "ProductionSet",
    "ProductionSystem",
    "ReferenceMatcher",
    "RuleSyntaxError",
    "Run",
    "Silence",
    "StepRecord",
    "WidthError",
    "__version__",
    "check_productions",
    "covers",
    "expand_passthrough",
    "format_rules",
    "load_rules",
    "make_matcher",
    "parse_rules",
    "write_jsonl",
]
