"""The mrcps error tree.

Every error mrcps raises on purpose derives from :class:`MrcpsError`::

    MrcpsError
    ├── RuleSyntaxError (+ ValueError)   a rule file or rule text is malformed
    ├── WidthError (+ ValueError)        a message or pattern has the wrong width
    ├── MessageError (+ ValueError)      a message is not a bit string
    ├── FeedError (+ ValueError)         a feed file line is malformed
    ├── ConfigError (+ ValueError)       an option or configuration value is invalid
    └── MissingExtraError (+ ImportError) an optional library is missing (names the extra)

Errors carry their context as attributes, and their ``str`` is one line that
names where and what, suitable for printing by the command-line tool.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ConfigError",
    "FeedError",
    "MessageError",
    "MissingExtraError",
    "MrcpsError",
    "RuleSyntaxError",
    "WidthError",
]


class MrcpsError(Exception):
    """Root of every error that mrcps raises deliberately."""


class RuleSyntaxError(MrcpsError, ValueError):
    """A production (rule) text is malformed.

    Attributes:
        path: file the text came from, or ``"<string>"``.
        line: 1-based line number.
        column: 1-based column of the offending character.
        reason: what was wrong and what was expected.
    """

    def __init__(self, reason: str, *, path: str | Path = "<string>", line: int = 1, column: int = 1) -> None:
        self.path = str(path)
        self.line = line
        self.column = column
        self.reason = reason
        super().__init__(f"{self.path}:{line}:{column}: {reason}")


class WidthError(MrcpsError, ValueError):
    """A message, condition or action does not have the system's width."""


class MessageError(MrcpsError, ValueError):
    """A message is not a string over {0,1} (or a pattern not over {0,1,*})."""


class FeedError(MrcpsError, ValueError):
    """A feed (external messages per step) is malformed.

    Attributes:
        path: the feed file.
        line: 1-based line number.
    """

    def __init__(self, reason: str, *, path: str | Path = "<feed>", line: int = 1) -> None:
        self.path = str(path)
        self.line = line
        self.reason = reason
        super().__init__(f"{self.path}:{line}: {reason}")


class ConfigError(MrcpsError, ValueError):
    """An option or configuration value is invalid."""


# cli
class MissingExtraError(MrcpsError, ImportError):
    """An optional library is not installed; the message names the extra that brings it.

    Attributes:
        module: the missing module.
        extra: the ``mrcps`` extra that installs it.
    """

    def __init__(self, module: str, extra: str) -> None:
        self.module = module
        self.extra = extra
        super().__init__(f"this needs {module}, which is not installed: pip install 'mrcps[{extra}]'")
