"""The users of a supervisor with access control: the ``user:password`` file and what each may publish.

A user ``robot<k>`` is robot k's processor and publishes on robot k's keys only
(:meth:`~mrcps.runtime.protocol.Keys.published_by`); every other user is a read-only observer.
Zenoh reads the same file in place (it is never copied), so it holds ``user:password`` lines only.
"""

from __future__ import annotations

from collections.abc import Iterable

from mrcps.errors import ConfigError
from mrcps.files import read_text
from mrcps.limits import MAX_SMALL_FILE_BYTES
from mrcps.runtime.protocol import Keys, robot_of_user

__all__ = ["access_rules", "check_users", "read_users"]


def read_users(path: str) -> dict[str, str]:
    """The ``user:password`` lines of a users file.

    A user ``robot<k>`` is robot k's processor and must name ``k`` canonically (``robot1``, never
    ``robot01`` or ``robot0``: key parsing would read another id); any other name is an observer.

    Raises:
        ConfigError: unreadable, a line that is not ``user:password``, a non-canonical robot
            name or a repeated user (one line naming the file and line).
    """
    out: dict[str, str] = {}
    lines = read_text(path, "users file", MAX_SMALL_FILE_BYTES, option="--users").splitlines()
    for n, line in enumerate(lines, 1):
        user, sep, pw = line.partition(":")
        if not sep or not user or not user.isprintable() or user != user.strip():
            raise ConfigError(
                f"{path}:{n}: expected user:password (no blank or comment lines: Zenoh reads the file too)"
            )
        robot_form, k = robot_of_user(user)
        if robot_form and k is None:
            digits = user.removeprefix("robot").lstrip("0")
            hint = (
                "robots are numbered from 1"
                if not digits
                else f"write robot{digits}"
                if len(digits) <= 9
                else "a robot id has at most 9 digits"
            )
            raise ConfigError(
                f"{path}:{n}: user {user!r} names no robot canonically ({hint}; "
                "a name not of the form robot<k> is a read-only observer)"
            )
        if user in out:
            raise ConfigError(f"{path}:{n}: user {user!r} appears twice (one line per user)")
        out[user] = pw
    return out


def access_rules(keys: Keys, users: Iterable[str]) -> dict[str, list[str]]:
    """What each user may publish on: user ``robot<k>`` robot k's own keys
    (:meth:`~mrcps.runtime.protocol.Keys.published_by`); any other user (an observer) nothing.

    Examples:
        >>> access_rules(Keys("s"), ["robot2", "robot02", "observer"])["robot2"][:1]
        ['mrcps/s/robot/2/join']
        >>> access_rules(Keys("s"), ["robot02", "observer"])
        {'robot02': [], 'observer': []}
    """
    acl: dict[str, list[str]] = {}
    for user in users:
        _, k = robot_of_user(user)
        acl[user] = keys.published_by(k) if k is not None else []
    return acl


def check_users(users: Iterable[str], robots: int, path: str) -> None:
    """Every robot of the run needs its user (no other user may publish its keys).

    Raises:
        ConfigError: some robot has no user ``robot<k>``.
    """
    have = set(users)
    missing = [k for k in range(1, robots + 1) if f"robot{k}" not in have]
    if missing:
        shown = ", ".join(f"robot{k}" for k in missing[:8]) + (", …" if len(missing) > 8 else "")
        raise ConfigError(
            f"--users {path}: no user for {len(missing)} of the {robots} robots ({shown}): only user "
            "robot<k> may join as robot k; add a line robot<k>:PASSWORD for each"
        )
