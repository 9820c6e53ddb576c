"""What one enforcer step decided: :class:`Decision`, and how it names the signals' bands.

>>> band_labels(("novelty", "cte"), (("N", "B1"), ("N", "B2")))[:3]
('novelty=N cte=N', 'novelty=N cte=B2', 'novelty=N cte=fault')
"""

from __future__ import annotations

from typing import Any, NamedTuple

from .edits import Command, Edit


class Decision(NamedTuple):
    """What the enforcer decided in one step."""

    step: int
    state: str
    level: int
    mode: str
    band: str
    fault: bool
    command: Command
    edit: Edit
    intervened: bool
    reason: str

    @property
    def warning(self) -> bool:
        """Lane-departure warning raised."""
        return self.edit.warning

    @property
    def handover(self) -> bool:
        """Hand-over to the human requested."""
        return self.edit.handover

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        record = self._asdict()
        record["command"] = list(self.command)
        record["edit"] = self.edit._asdict()
        return record


def band_labels(signals: tuple[str, ...], zones: tuple[tuple[str, ...], ...]) -> tuple[str, ...]:
    """``Decision.band`` per signal-values index: ``novelty=B2 uncertainty=N``."""
    labels = [""]
    for name, names in zip(signals, zones):
        values = [f"{name}={z}" for z in names] + [f"{name}=fault"]
        labels = [f"{a} {v}".strip() for a in labels for v in values]
    return tuple(labels)
