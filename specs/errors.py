"""The roots of every DeepGuard error and warning, and the errors of the spec language.

This is the lowest layer: each package defines its own errors in its ``errors`` module
(:mod:`deepguard.enforcer.errors`, :mod:`deepguard.proofs.errors`,
:mod:`deepguard.monitors.errors`, :mod:`deepguard.testbed.errors`), all under these roots.

>>> from deepguard.specs.errors import DeepGuardError, DeepGuardWarning, SpecError
>>> issubclass(SpecError, DeepGuardError), issubclass(DeepGuardWarning, UserWarning)
(True, True)
"""

from __future__ import annotations


class DeepGuardError(Exception):
    """Root of every error DeepGuard raises on purpose."""


class DeepGuardWarning(UserWarning):
    """Root of every warning DeepGuard issues (filter them all with this class)."""


class SpecError(DeepGuardError, ValueError):
    """A guard spec is malformed.

    Carries the field path (``loc``, e.g. ``("levels", "L2", "actions", 1)``) and, for YAML
    input, the 1-based ``line`` and ``column`` of the offending node.

    >>> err = SpecError("bad", loc=("bands", "B2"), line=7, column=3, source="x.yaml")
    >>> str(err)
    'x.yaml:7:3: bands.B2: bad'
    """

    def __init__(
        self,
        message: str,
        *,
        loc: tuple[str | int, ...] = (),
        line: int | None = None,
        column: int | None = None,
        source: str | None = None,
        errors: list[SpecError] | None = None,
    ) -> None:
        self.message = message
        self.loc = tuple(loc)
        self.line = line
        self.column = column
        self.source = source
        self.errors = errors if errors is not None else [self]
        super().__init__(self._render())

    @property
    def field(self) -> str:
        """The dotted field path, e.g. ``levels.L2.actions.1`` (empty for the document root)."""
        return ".".join(str(part) for part in self.loc)

    def _render(self) -> str:
        if len(self.errors) > 1 or self.errors[0] is not self:
            return "\n".join(e._render_one() for e in self.errors)
        return self._render_one()

    def _render_one(self) -> str:
        where = self.source or "<spec>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        field = f" {self.field}:" if self.loc else ""
        return f"{where}:{field} {self.message}"


class CalibrationError(DeepGuardError, ValueError):
    """Thresholds cannot be calibrated from the given errors (too few, non-finite, ...)."""
