"""One error tree: every exception and warning class of every package derives from the roots
in :mod:`deepguard.specs.errors` and is defined in its own package's ``errors`` module
(docs/architecture.md §4).

The walk imports every module (torch, gymnasium, ... included), so it runs in a fresh process
and leaves this one as it was."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from typing import Any

import pytest

from deepguard.specs.errors import DeepGuardError, DeepGuardWarning

PACKAGES = (
    "deepguard",
    "deepguard.specs",
    "deepguard.enforcer",
    "deepguard.proofs",
    "deepguard.monitors",
    "deepguard.testbed",
)

#: Classes allowed outside the tree, with the reason. LocatedValueError is the signal the
#: whole-spec validators raise inside pydantic (a ValueError, which pydantic wraps into a
#: ValidationError and the loader into a SpecError, so it never reaches a caller); it lives in
#: specs/model.py, which is being rewritten (issue 18, item 1): derive it from DeepGuardError
#: in specs/errors.py there and this entry goes.
OUTSIDE_THE_TREE = {"deepguard.specs.model.LocatedValueError"}

_WALK = """
import importlib, inspect, json, pkgutil, sys
from deepguard.specs.errors import DeepGuardError, DeepGuardWarning
names, skipped, found = [], [], []
for package in PACKAGES:
    names.append(package)
    path = importlib.import_module(package).__path__
    names += [m.name for m in pkgutil.walk_packages(path, package + ".")]
modules = []
for name in sorted(set(names)):
    if name.rsplit(".", 1)[-1] == "__main__":  # would run the CLI
        continue
    try:
        modules.append(importlib.import_module(name))
    except ModuleNotFoundError as exc:  # an extra that is not installed here
        if (exc.name or "").split(".")[0] == "deepguard":
            raise
        skipped.append(name)
for module in modules:
    for obj in vars(module).values():
        if inspect.isclass(obj) and issubclass(obj, BaseException) \\
                and obj.__module__ == module.__name__:
            found.append({
                "name": module.__name__ + "." + obj.__qualname__,
                "module": obj.__module__,
                "warning": issubclass(obj, Warning),
                "rooted": issubclass(obj, DeepGuardWarning if issubclass(obj, Warning)
                                     else DeepGuardError),
            })
print(json.dumps({"modules": [m.__name__ for m in modules], "skipped": skipped,
                  "classes": found}))
"""


@pytest.fixture(scope="module")
def walk() -> dict[str, Any]:
    """Every module of every package imported in a fresh process, and its exception classes."""
    code = f"PACKAGES = {PACKAGES!r}\n{_WALK}"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_walk_sees_every_package_and_the_known_errors(walk: dict[str, Any]) -> None:
    names = {c["name"] for c in walk["classes"]}
    assert {
        "deepguard.specs.errors.DeepGuardError",
        "deepguard.specs.errors.DeepGuardWarning",
        "deepguard.enforcer.errors.EnforcerError",
        "deepguard.proofs.errors.ProofError",
        "deepguard.proofs.errors.CertificateError",
        "deepguard.monitors.errors.GammaFitWarning",
    } <= names
    assert set(PACKAGES) <= set(walk["modules"])
    assert "deepguard.monitors.errors" in walk["modules"]


def test_every_error_and_warning_derives_from_the_root(walk: dict[str, Any]) -> None:
    outside = [
        c["name"] for c in walk["classes"] if not c["rooted"] and c["name"] not in OUTSIDE_THE_TREE
    ]
    assert outside == [], "derive these from DeepGuardError / DeepGuardWarning"


def test_every_error_is_defined_in_its_packages_errors_module(walk: dict[str, Any]) -> None:
    misplaced = []
    for c in walk["classes"]:
        package = max((p for p in PACKAGES if c["name"].startswith(f"{p}.")), key=len)
        if c["module"] != f"{package}.errors" and c["name"] not in OUTSIDE_THE_TREE:
            misplaced.append(f"{c['name']} (define it in {package}.errors)")
    assert misplaced == []


@pytest.mark.parametrize(
    "module,name",
    [
        ("deepguard", "DeepGuardError"),
        ("deepguard", "DeepGuardWarning"),
        ("deepguard", "SpecError"),
        ("deepguard.specs", "CalibrationError"),
        ("deepguard.enforcer", "EnforcerError"),
        ("deepguard.proofs", "ProofError"),
        ("deepguard.proofs", "CertificateError"),
        ("deepguard.monitors", "MonitorFault"),
        ("deepguard.monitors", "GammaFitWarning"),
        ("deepguard.monitors", "SignalError"),
        ("deepguard.testbed", "TestbedError"),
    ],
)
def test_public_names_are_importable_from_their_package(module: str, name: str) -> None:
    package = importlib.import_module(module)
    assert issubclass(getattr(package, name), (DeepGuardError, DeepGuardWarning))
    assert name in package.__all__
