"""The DeepGuard enforcer: spec → automaton compiler, runtime O → O′ editor, audit log.

Imports neither torch nor gymnasium (``GuardedEnv``, the gymnasium wrapper, imports gymnasium
when first used), so it runs in a minimal process on a vehicle computer.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> Enforcer(compile_spec(spec), bands=spec.bands.resolve()).state
'NOMINAL'
"""

from typing import Any

from .adapters import INFO_KEY, Guard, GuardStep
from .audit import AuditLog
from .automaton import Automaton, StateInfo, Symbol, Table, make_alphabet, symbol_index
from .compiler import compile_spec, level_edit, zone_levels
from .edits import IDENTITY, Command, Edit
from .runtime import Decision, Enforcer

__all__ = [
    "IDENTITY",
    "INFO_KEY",
    "Guard",
    "GuardStep",
    "GuardedEnv",
    "AuditLog",
    "Automaton",
    "Command",
    "Decision",
    "Edit",
    "Enforcer",
    "StateInfo",
    "Symbol",
    "Table",
    "compile_spec",
    "level_edit",
    "make_alphabet",
    "symbol_index",
    "zone_levels",
]


def __getattr__(name: str) -> Any:
    if name == "GuardedEnv":  # loads gymnasium, so only on demand
        from . import adapters

        return adapters.GuardedEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
