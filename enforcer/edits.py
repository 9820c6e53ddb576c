"""Command edits: how the enforcer turns the ADS command O into O′.

An edit only restricts: it caps throttle, puts a floor under the brake and raises flags
(lane-departure warning, hand-over request). It never adds throttle or removes brake, and it
never touches steering.

>>> Edit(max_throttle=0.05).apply(Command(0.1, 0.6, 0.0))
Command(steer=0.1, throttle=0.05, brake=0.0)
>>> IDENTITY.apply(Command(0.1, 0.6, 0.0))
Command(steer=0.1, throttle=0.6, brake=0.0)
"""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    """A driving command, in CarRacing's action order: steer, throttle (gas), brake."""

    steer: float
    throttle: float
    brake: float


class Edit(NamedTuple):
    """A restriction of the command plus guard flags. The default is the identity edit."""

    max_throttle: float = 1.0
    min_brake: float = 0.0
    warning: bool = False
    handover: bool = False

    @property
    def is_identity(self) -> bool:
        """True when the edit changes nothing and raises no flag.

        >>> IDENTITY.is_identity, Edit(warning=True).is_identity
        (True, False)
        """
        return (
            self.max_throttle >= 1.0
            and self.min_brake <= 0.0
            and not self.warning
            and not self.handover
        )

    def apply(self, command: Command) -> Command:
        """O′ for the command O: throttle capped, brake floored; the identity returns O itself."""
        if self.max_throttle >= 1.0 and self.min_brake <= 0.0:
            return command
        steer, throttle, brake = command
        return Command(
            steer,
            throttle if throttle <= self.max_throttle else self.max_throttle,
            brake if brake >= self.min_brake else self.min_brake,
        )

    def covers(self, other: Edit) -> bool:
        """True when this edit is at least as restrictive as ``other`` on every axis.

        >>> Edit(max_throttle=0.0, min_brake=0.8, warning=True).covers(Edit(max_throttle=0.1))
        True
        """
        return (
            self.max_throttle <= other.max_throttle
            and self.min_brake >= other.min_brake
            and self.warning >= other.warning
            and self.handover >= other.handover
        )

    def join(self, other: Edit) -> Edit:
        """The least edit at least as restrictive as both (restrictions compose).

        >>> Edit(max_throttle=0.1).join(Edit(min_brake=0.8)).min_brake
        0.8
        """
        return Edit(
            min(self.max_throttle, other.max_throttle),
            max(self.min_brake, other.min_brake),
            self.warning or other.warning,
            self.handover or other.handover,
        )

    def describe(self) -> str:
        """Human-readable summary, e.g. ``throttle<=0.05, warning``.

        >>> IDENTITY.describe()
        'identity'
        """
        parts = []
        if self.max_throttle < 1.0:
            parts.append(f"throttle<={self.max_throttle:g}")
        if self.min_brake > 0.0:
            parts.append(f"brake>={self.min_brake:g}")
        if self.warning:
            parts.append("warning")
        if self.handover:
            parts.append("hand-over request")
        return ", ".join(parts) or "identity"


IDENTITY = Edit()
