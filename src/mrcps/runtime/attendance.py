"""Who is live and who is absent, and why: the supervisor's absence log.

A robot is live while its processor posts; it is marked absent when its processor stalls past the
step timeout or its session ends (its segment stays empty and its robot halts), and is back with
its next post. Each change is one line naming the robot; each absence is logged with the step of
the list it was noticed at (a checkpoint keeps the log, a trace's absences can be replayed).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple

__all__ = ["Absence", "Attendance"]


class Absence(NamedTuple):
    """One absence: the step of the list it was noticed at, the robot (1…r), the reason."""

    step: int
    robot: int
    reason: str


class Attendance:
    """The live robots, each robot's last reason for being absent, and the absence log.

    Args:
        names: each robot's name, robot 1 first.
        say: where the event lines go.
        log: the absences so far (a resumed run's, from its checkpoint).

    Examples:
        >>> lines = []
        >>> a = Attendance(["r1", "r2"], lines.append)
        >>> a.join(1); a.join(2); a.mark_absent(2, "stalled", 4)
        >>> sorted(a.live), a.log, a.reason(2), a.reason(1)
        ([1], [Absence(step=4, robot=2, reason='stalled')], 'stalled', 'absent')
        >>> a.back(2, 6); lines[-1]
        'robot 2 is back at step 6'
    """

    def __init__(
        self, names: Sequence[str], say: Callable[[str], None], log: Iterable[tuple[int, int, str]] = ()
    ) -> None:
        self.names, self._say = list(names), say
        self.live: set[int] = set()
        self.log: list[tuple[int, int, str]] = [Absence(*a) for a in log]
        self._why: dict[int, str] = {}

    def reason(self, k: int) -> str:
        """Robot ``k``'s last reason for being absent (``"absent"`` if it has none)."""
        return self._why.get(k, "absent")

    def join(self, k: int) -> None:
        """Robot ``k``'s processor joined: it is live."""
        self.live.add(k)

    def back(self, k: int, step: int) -> None:
        """Robot ``k`` posted for ``step``: live again if it was absent (said so)."""
        if k not in self.live:
            self.live.add(k)
            self._say(f"robot {k} is back at step {step}")

    def mark_absent(self, k: int, why: str, step: int) -> None:
        """Robot ``k`` is absent at the list of ``step`` (logged and said, if it was live)."""
        self._why[k] = why
        if k in self.live:
            self.live.discard(k)
            self.log.append(Absence(step, k, why))
            self._say(
                f"robot {k} ({self.names[k - 1]}) marked absent at step {step}: {why}; "
                "its segment stays empty and its robot halts"
            )

    def session_ended(self, k: int, why: str, step: int) -> None:
        """Robot ``k``'s session ended at ``step``: absent now, and said so if it already was."""
        if k in self.live:
            self.mark_absent(k, why, step)
        else:  # already absent (stalled): say that its session is over too
            self._why[k] = why
            self._say(f"robot {k} ({self.names[k - 1]}): its session ended at step {step}: {why}")

    def replayed(self, k: int, why: str, listed: int, step: int, before: Iterable[int]) -> None:
        """Robot ``k`` is absent at ``step`` because the replayed trace says so (logged once, at the
        list of step ``listed``, unless it was absent at the step ``before`` too)."""
        self._why[k] = why
        if k not in before and (listed, k, why) not in self.log:
            self.log.append(Absence(listed, k, why))
            self._say(f"robot {k} ({self.names[k - 1]}) absent at step {step} (replayed): {why}")
