"""The whole-spec checks of a :class:`~deepguard.specs.core.GuardSpec` (cross references).

Each problem is a :class:`~deepguard.specs.model.LocatedValueError` naming its field, so the
loader reports the YAML line.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> check_spec(load_spec(shipped_spec_path("deepguard-aware")))  # no problem: returns None
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .model import LocatedValueError

if TYPE_CHECKING:
    from .core import GuardSpec, LevelV2


def check_spec(spec: GuardSpec) -> None:
    """Raise every cross-reference problem of ``spec`` found (see the module docstring): the
    checks that do not depend on each other all run, so two bad triggers are two problems."""
    problems: list[LocatedValueError] = []

    def attempt(check: Callable[..., object], *args: Any) -> bool:
        try:
            check(*args)
        except LocatedValueError as exc:
            problems.extend(exc.problems)
            return False
        return True

    levels_ok = all([attempt(_check_level, spec, i, lv) for i, lv in enumerate(spec.levels)])
    attempt(_check_signal_roles, spec)
    attempt(_check_fault_level, spec)
    actions_ok = attempt(_check_action_names, spec)
    if levels_ok and actions_ok:  # the top level's restriction reads its (known) actions
        attempt(_check_top_brakes, spec)
    attempt(_check_cells, spec)
    for i in range(len(spec.levels)):
        attempt(spec.trigger, i)
    attempt(spec.heal_unless)
    attempt(_check_overrides, spec)
    attempt(_check_resume, spec)
    if spec.spec_version == 2:
        attempt(_check_speeds, spec)
    LocatedValueError.raise_all(problems)


def _check_fault_level(spec: GuardSpec) -> None:
    from .core import NO_FAULT_FLOOR

    names = [lv.name for lv in spec.levels]
    if spec.fault_level not in (None, NO_FAULT_FLOOR, *names):
        raise LocatedValueError(
            f"no level {spec.fault_level!r}; levels: {', '.join(names)} "
            f"(or {NO_FAULT_FLOOR}: no floor)",
            ("fault_level",),
        )


def _check_action_names(spec: GuardSpec) -> None:
    from .core import BEHAVIOURS

    for name in spec.actions:
        if name in BEHAVIOURS:
            raise LocatedValueError(f"{name!r} is a behaviour, not an edit", ("actions", name))


def _check_top_brakes(spec: GuardSpec) -> None:
    from .restrictions import action_restriction

    top = spec.levels[-1]
    cap, floor, _, _ = action_restriction(spec, top.actions, 0)
    if spec.spec_version == 2 and (cap > 0.0 or floor <= 0.0):
        raise LocatedValueError(
            f"the top level {top.name!r} must brake (throttle 0, a brake floor > 0): add "
            "emergency_brake or an action with max_throttle 0 and min_brake > 0",
            ("levels", len(spec.levels) - 1, "actions"),
        )


def _check_cells(spec: GuardSpec) -> None:
    from .core import MAX_CELLS

    states, symbols = spec.cells()
    if states * symbols > MAX_CELLS:
        raise LocatedValueError(
            f"the automaton would have {states} states x {symbols} symbols = "
            f"{states * symbols:,} cells, more than the {MAX_CELLS:,} a spec may have "
            "(fewer signals, cut points, speed cuts, a shorter recover_after, or a smaller "
            "warning_after: a self-healing first level has warning_after x recover_after "
            "states)",
            ("levels",),
        )


def _check_signal_roles(spec: GuardSpec) -> None:
    """``decides`` and ``measures`` name requirements; an advisory signal decides nothing; a
    measuring signal is on the ``error`` scale (its cuts are in the requirement's units)."""
    for name, signal in spec.signals.items():
        loc = ("signals", name)
        if signal.decides is not None:
            if signal.role == "advisory":
                raise LocatedValueError(
                    "an advisory signal decides no requirement: drop `decides` or make it "
                    "`role: decisive`",
                    (*loc, "decides"),
                )
            if not signal.decides:
                raise LocatedValueError(
                    "`decides: []` would make the signal advisory: write `role: advisory`",
                    (*loc, "decides"),
                )
            for k, req in enumerate(signal.decides):
                if req not in spec.requirements:
                    raise LocatedValueError(
                        f"no requirement {req!r}; requirements: {', '.join(spec.requirements)}",
                        (*loc, "decides", k),
                    )
        if signal.measures is not None:
            if signal.measures not in spec.requirements:
                raise LocatedValueError(
                    f"no requirement {signal.measures!r}; requirements: "
                    f"{', '.join(spec.requirements)}",
                    (*loc, "measures"),
                )
            if signal.scale != "error":
                raise LocatedValueError(
                    "a signal that measures a requirement's quantity has cuts in its units: "
                    "use `scale: error`",
                    (*loc, "measures"),
                )


def _check_speeds(spec: GuardSpec) -> None:
    """A speed cut or speed-limit target below ``stop_speed`` would redefine *stopped*."""
    stop = spec.vehicle.stop_speed
    why = f"below vehicle.stop_speed ({stop:g} m/s): it would redefine 'stopped' (zone 0)"
    for j, cut in enumerate(spec.vehicle.speed_cuts):
        if cut < stop:
            raise LocatedValueError(f"speed cut {cut:g} is {why}", ("vehicle", "speed_cuts", j))
    for name, action in spec.actions.items():
        if action.speed_limit is not None and action.speed_limit.target < stop:
            raise LocatedValueError(
                f"speed_limit target {action.speed_limit.target:g} is {why}",
                ("actions", name, "speed_limit", "target"),
            )


def _check_resume(spec: GuardSpec) -> None:
    """``resume.calm`` names declared signals, once each; there is a level below the top to
    resume into; the cap's target does not redefine *stopped*."""
    rule = spec.resume
    if rule is None:
        return
    problems = []
    if len(spec.levels) < 2:
        problems.append(
            LocatedValueError(
                "the ADS resumes into the highest level below the top: declare at least two levels",
                ("resume",),
            )
        )
    for k, name in enumerate(rule.calm or ()):
        if name not in spec.signals:
            problems.append(
                LocatedValueError(
                    f"unknown signal {name!r}; declared: {', '.join(spec.signals)}",
                    ("resume", "calm", k),
                )
            )
        elif rule.calm is not None and rule.calm.index(name) != k:
            problems.append(
                LocatedValueError(f"signal {name!r} is listed twice", ("resume", "calm", k))
            )
    target = rule.speed_cap.target
    if target < spec.vehicle.stop_speed:
        problems.append(
            LocatedValueError(
                f"speed_cap target {target:g} is below vehicle.stop_speed "
                f"({spec.vehicle.stop_speed:g} m/s): it would redefine 'stopped' (zone 0)",
                ("resume", "speed_cap", "target"),
            )
        )
    LocatedValueError.raise_all(problems)


def _check_level(spec: GuardSpec, i: int, level: LevelV2) -> None:
    from .core import BEHAVIOURS, BUILTIN_ACTIONS, RESERVED_STATES

    names = [lv.name for lv in spec.levels]
    if level.name in RESERVED_STATES or names.count(level.name) > 1:
        raise LocatedValueError(
            f"level name {level.name!r} is reserved or repeated", ("levels", i, "name")
        )
    unknown = [r for r in level.protects if r not in spec.requirements]
    if unknown:
        raise LocatedValueError(
            f"names undeclared requirement(s) {unknown}; declared: {sorted(spec.requirements)}",
            ("levels", i, "protects"),
        )
    known = set(spec.actions) | set(BUILTIN_ACTIONS) | set(BEHAVIOURS)
    for j, action in enumerate(level.actions):
        if action not in known:
            raise LocatedValueError(
                f"unknown action {action!r}; known: {', '.join(sorted(known))}",
                ("levels", i, "actions", j),
            )
    if i > 0 and level.heal_unless is not None:
        raise LocatedValueError(
            "only the first level self-heals: heal_unless belongs there",
            ("levels", i, "heal_unless"),
        )


def _check_overrides(spec: GuardSpec) -> None:
    """Every band an override names is a band of a declared signal (all problems at once)."""
    problems = []
    for i, override in enumerate(spec.overrides):
        for name, band in override.bands.items():
            loc = ("overrides", i, "bands", name)
            if name not in spec.signals:
                problems.append(
                    LocatedValueError(
                        f"unknown signal {name!r}; declared: {', '.join(spec.signals)}", loc
                    )
                )
                continue
            zones = spec.signals[name].zones
            if band != "fault" and band not in zones:
                problems.append(
                    LocatedValueError(
                        f"{band!r} is not a band of {name} ({', '.join(zones)}, or fault)", loc
                    )
                )
    LocatedValueError.raise_all(problems)
