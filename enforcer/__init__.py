"""The DeepGuard enforcer: spec → automaton compiler, runtime O → O′ editor, audit log.

Imports neither torch, numpy nor gymnasium, so it runs in a minimal process on a vehicle
computer: ``GuardedEnv``, the gymnasium wrapper, lives in :mod:`deepguard.enforcer.gym`, which
is imported (with gymnasium) on the first access to ``deepguard.enforcer.GuardedEnv``.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> Enforcer(compile_spec(spec)).state
'NOMINAL'
"""

from typing import Any

from .adapters import INFO_KEY, Guard, GuardOutput, OnReading
from .audit import AuditLog, JsonlSink
from .automaton import (
    Automaton,
    ProofStamp,
    StateInfo,
    Symbol,
    Table,
    make_alphabet,
    symbol_index,
)
from .compiler import compile_spec, demanded_levels, level_edit
from .edits import IDENTITY, Command, Edit
from .errors import EnforcerError
from .runtime import FAIL_SAFE_COMMAND, Decision, Enforcer

__all__ = [
    "FAIL_SAFE_COMMAND",
    "IDENTITY",
    "INFO_KEY",
    "Guard",
    "GuardOutput",
    "OnReading",
    "GuardedEnv",
    "AuditLog",
    "Automaton",
    "Command",
    "Decision",
    "Edit",
    "Enforcer",
    "ProofStamp",
    "EnforcerError",
    "StateInfo",
    "JsonlSink",
    "Symbol",
    "Table",
    "compile_spec",
    "demanded_levels",
    "level_edit",
    "make_alphabet",
    "symbol_index",
]


def __getattr__(name: str) -> Any:
    if name == "GuardedEnv":  # loads gymnasium, so only on demand
        from .gym import GuardedEnv

        return GuardedEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
