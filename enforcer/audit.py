"""The audit log: every intervention, state change and fault the enforcer decided.

>>> log = AuditLog()
>>> len(log)
0
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .runtime import Decision


class AuditLog:
    """Append-only record of the decisions that matter (nothing is dropped).

    A decision is recorded when the enforcer edits the command or raises a flag, when the state
    changes, or when the input was faulty. With ``sink`` (a text file), each record is also
    written as one JSON line as it happens, so a crash of the host loses nothing already decided.
    """

    def __init__(self, sink: IO[str] | None = None) -> None:
        self.records: list[Decision] = []
        self.sink = sink

    def append(self, decision: Decision) -> None:
        """Record ``decision`` (and write it to the sink, if any)."""
        self.records.append(decision)
        if self.sink is not None:
            self.sink.write(json.dumps(decision.to_dict()) + "\n")

    def clear(self) -> None:
        """Forget the records kept in memory (the sink keeps what it was given)."""
        self.records.clear()

    def interventions(self) -> list[Decision]:
        """Records whose edit changed the command or raised a flag."""
        return [d for d in self.records if d.intervened]

    def to_dicts(self) -> list[dict[str, Any]]:
        """The records as plain dictionaries (JSON-ready)."""
        return [d.to_dict() for d in self.records]

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[Decision]:
        return iter(self.records)
