"""DeepGuard: runtime safety guards for DNN-driven vehicles.

The facade re-exports the main entry points lazily, so ``import deepguard`` loads neither torch
nor gymnasium:

>>> import deepguard, sys
>>> spec = deepguard.load_spec(deepguard.shipped_spec_path())
>>> enforcer = deepguard.Enforcer(deepguard.compile_spec(spec))
>>> deepguard.check(enforcer.automaton).holds, "torch" in sys.modules
(True, False)
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "__version__": "deepguard.specs.tool",
    "load_spec": "deepguard.specs",
    "parse_spec": "deepguard.specs",
    "shipped_spec_path": "deepguard.specs",
    "GuardSpec": "deepguard.specs",
    "spec_from_data": "deepguard.specs",
    "Verdict": "deepguard.specs",
    "DeepGuardError": "deepguard.specs",
    "DeepGuardWarning": "deepguard.specs",
    "SpecError": "deepguard.specs",
    "compile_spec": "deepguard.enforcer",
    "Enforcer": "deepguard.enforcer",
    "Automaton": "deepguard.enforcer",
    "Command": "deepguard.enforcer",
    "check": "deepguard.proofs",
    "prove": "deepguard.proofs",
    "make_certificate": "deepguard.proofs",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'deepguard' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
