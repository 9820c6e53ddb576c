"""The single exception root of DeepGuard and its branches.

>>> from deepguard.specs.errors import DeepGuardError, SpecError
>>> issubclass(SpecError, DeepGuardError)
True
"""

from __future__ import annotations


class DeepGuardError(Exception):
    """Root of every error DeepGuard raises on purpose."""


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


class MonitorFault(DeepGuardError):
    """A monitor could not score a frame; the enforcer maps this to the spec's fail-safe band."""


class EnforcerError(DeepGuardError):
    """The enforcer was used wrongly (e.g. a score given without resolved band thresholds)."""


class ProofError(DeepGuardError, ValueError):
    """The prover or the mutation campaign was asked for something it cannot do (an unknown
    property, a sample of no mutants)."""


class CertificateError(DeepGuardError):
    """A proof certificate does not match the spec or automaton it claims to cover."""
