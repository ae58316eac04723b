"""The mrcps error tree.

Every error mrcps raises on purpose derives from :class:`MrcpsError`::

    MrcpsError
    ├── RuleSyntaxError (+ ValueError)     a rule file or rule text is malformed (.path .line .column)
    ├── WidthError (+ ValueError)          a message or pattern has the wrong width
    ├── MessageError (+ ValueError)        a message is not a bit string
    ├── FeedError (+ ValueError)           a feed file line is malformed (.path .line)
    ├── ConfigError (+ ValueError)         an option or configuration value is invalid (.path .line .key .option)
    │   ├── LimitError                     a size past a documented limit (.limit .value .maximum)
    │   └── CheckpointError                a checkpoint cannot be written or resumed
    ├── LockError (+ ValueError)           a lock request the lock manager refuses
    ├── TransportError                   the network transport failed (no peer, refused, closed)
    │   └── FrameError (+ ValueError)      a network frame is refused: malformed, stale, not the sender's
    └── MissingExtraError (+ ImportError)  an optional dependency is not installed (.extra .module)

Errors carry their context as attributes, and their ``str`` is one line that
names where and what, suitable for printing by the command-line tool. Library
code never names a command-line flag: the command line adds that (``option``).
Long tokens quoted in a message are cut (:func:`cut`), so a message stays one
short line whatever the input.

Examples:
    >>> str(MissingExtraError("render", "Pillow", "drawing a GIF"))
    "drawing a GIF needs Pillow, which is not installed: pip install 'mrcps[render]'"
    >>> cut("0" * 100)
    "'0000000000000000000000000000000000000000…' (100 characters)"
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "CheckpointError",
    "ConfigError",
    "FeedError",
    "FrameError",
    "LimitError",
    "LockError",
    "MessageError",
    "MissingExtraError",
    "MrcpsError",
    "RuleSyntaxError",
    "TransportError",
    "WidthError",
    "cut",
]

#: the most characters of an input token an error message quotes
QUOTE_LIMIT = 40


def cut(token: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(token)``, cut to ``limit`` characters (and its length named) when longer."""
    text = token if isinstance(token, str) else str(token)
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}"[:-1] + f"…' ({len(text)} characters)"


def _where(path: str | None, line: int | None, column: int | None = None) -> str:
    parts = [p for p in (path, None if line is None else str(line), None if column is None else str(column)) if p]
    return ":".join(parts) + ": " if parts else ""


def _restore(cls: type[MrcpsError], message: str, state: dict[str, object]) -> MrcpsError:
    err = cls.__new__(cls)
    Exception.__init__(err, message)
    err.__dict__.update(state)
    return err


class MrcpsError(Exception):
    """Root of every error that mrcps raises deliberately."""

    def __reduce__(self) -> tuple[object, ...]:
        # keyword-only context attributes survive pickling (errors cross process boundaries)
        return (_restore, (type(self), str(self), dict(self.__dict__)))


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
        line: 1-based line number (0: the file as a whole).
    """

    def __init__(self, reason: str, *, path: str | Path = "<feed>", line: int = 1) -> None:
        self.path = str(path)
        self.line = line
        self.reason = reason
        super().__init__(f"{self.path}:{line}: {reason}")


class ConfigError(MrcpsError, ValueError):
    """An option or configuration value is invalid.

    Attributes:
        reason: what was wrong.
        path: the configuration file, when one is to blame.
        line: its line, when known.
        key: the dotted configuration key (``world.width``), when one is to blame.
        option: the command-line option, set only by the command line.
    """

    def __init__(
        self,
        reason: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        key: str | None = None,
        option: str | None = None,
    ) -> None:
        self.reason = reason
        self.path = None if path is None else str(path)
        self.line, self.key, self.option = line, key, option
        where = _where(self.path, line)
        if option is not None:
            where += f"{option}: "
        if key is not None:
            where += f"{key}: "
        super().__init__(where + reason)


class LimitError(ConfigError):
    """A size past a documented limit (:mod:`mrcps.limits`), refused before any work is done.

    Attributes:
        limit: the limit's name (``"width"``, ``"robots"``, ...).
        value: the size asked for.
        maximum: the largest size allowed.
    """

    def __init__(
        self,
        limit: str,
        value: int,
        maximum: int,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        key: str | None = None,
        option: str | None = None,
    ) -> None:
        self.limit, self.value, self.maximum = limit, value, maximum
        shown = f"{value:,}" if value.bit_length() < 200 else "a number of more than 60 digits"
        super().__init__(
            f"{limit} {shown} is past the limit of {maximum:,}", path=path, line=line, key=key, option=option
        )


class CheckpointError(ConfigError):
    """A checkpoint that cannot be written or resumed: unreadable, corrupt, from another version or run."""


class LockError(MrcpsError, ValueError):
    """A lock request the lock manager refuses (a quadrant already held, or not the requester's)."""


class TransportError(MrcpsError):
    """The network transport failed: no peer answers, a session cannot open, or it closed."""


class FrameError(TransportError, ValueError):
    """A network frame that is refused: malformed, stale, or not the sender's to send."""


class MissingExtraError(MrcpsError, ImportError):
    """An optional dependency is not installed; the message names the extra that brings it.

    Attributes:
        extra: the mrcps extra (``pip install 'mrcps[extra]'``).
        module: the missing package.
        feature: what needed it.
    """

    def __init__(self, extra: str, module: str, feature: str = "this feature") -> None:
        self.extra, self.module, self.feature = extra, module, feature
        super().__init__(f"{feature} needs {module}, which is not installed: pip install 'mrcps[{extra}]'")
