"""Hypothesis strategies for specs, verdict traces and commands.

hypothesis is a test dependency (the ``test`` extra), so this module imports it only when a
strategy is built: importing (or listing) :mod:`deepguard.proofs` never needs it, and a
strategy built without it raises :class:`ModuleNotFoundError` naming the install command
(from a checkout ``pip install -e ".[test]"``).

``guard_specs()`` draws arbitrary *well-designed* specs: any bands in order (absolute or FAR,
with or without the warning cut), any timing within the absolute floors (a braking level holds
at least 0.5 s, ``stop_speed`` at most 1 m/s), any action parameters that keep an emergency
brake a brake and every level more restrictive than the one below, nested actions L1 ⊆ L2 ⊆
L3 with L1 warning and L3 braking and disengaging, a monitor fault treated as B3. The
catalogue must hold on every one of them. ``any_spec_documents()`` draws schema-valid specs
that may break anything (random actions, triggers, fault band, overrides).

>>> from hypothesis import given, settings
>>> @settings(max_examples=5)
... @given(guard_specs())
... def test(spec):
...     assert spec.levels[2].trigger == "novelty >= B3"
>>> test()
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, Any

from deepguard.specs import GuardSpec, SpecV1, to_guard_spec
from deepguard.specs.tool import install_command

if TYPE_CHECKING:
    from hypothesis.strategies import DrawFn, SearchStrategy

#: What a strategy built without hypothesis says.
MISSING_HYPOTHESIS = (
    f"deepguard.proofs.strategies needs hypothesis (a test dependency): {install_command('test')}"
)


def _st() -> ModuleType:
    """``hypothesis.strategies``, imported now; without hypothesis, an error naming the extra."""
    try:
        from hypothesis import strategies
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(MISSING_HYPOTHESIS, name="hypothesis") from exc
    return strategies


_L1_EXTRA = ("lane_departure_warning",)


def band_documents() -> SearchStrategy[dict[str, Any]]:
    """The ``bands`` mapping of a valid spec.

    >>> from hypothesis import find
    >>> sorted(find(band_documents(), lambda bands: "warn" in bands))
    ['B1', 'B2', 'B3', 'scale', 'warn']
    """
    return _st().composite(_draw_bands)()


def _draw_bands(draw: DrawFn) -> dict[str, Any]:
    st = _st()
    scale = draw(st.sampled_from(["error", "far"]))
    with_warn = draw(st.booleans())
    n = 4 if with_warn else 3
    if scale == "error":
        values = sorted(
            draw(
                st.lists(
                    st.floats(1e-4, 10.0, allow_nan=False),
                    min_size=n,
                    max_size=n,
                    unique=True,
                )
            )
        )
    else:
        values = sorted(
            draw(
                st.lists(st.floats(1e-6, 0.5, allow_nan=False), min_size=n, max_size=n, unique=True)
            ),
            reverse=True,
        )
    names = ["B1", "warn", "B2", "B3"] if with_warn else ["B1", "B2", "B3"]
    return {"scale": scale, **dict(zip(names, values))}


def spec_documents() -> SearchStrategy[dict[str, Any]]:
    """Plain-data spec documents (what YAML would give) for well-designed guards.

    >>> from hypothesis import find
    >>> find(spec_documents(), lambda doc: True)["levels"]["L3"]["actions"][-2:]
    ['emergency_brake', 'safe_disengagement']
    """
    return _st().composite(_draw_spec_document)()


def _draw_spec_document(draw: DrawFn) -> dict[str, Any]:
    st = _st()
    l1 = ["self_healing", "lane_departure_warning"]  # a level that only heals does nothing
    l2 = l1 + ["speed_reduction"]
    l3 = (
        l2
        + [a for a in ("speed_reduction",) if a not in l2]
        + [
            "emergency_brake",
            "safe_disengagement",
        ]
    )
    sr_throttle = draw(st.floats(0.0, 0.95))
    return {
        "name": draw(st.text("abcdefghijklmnopqrstuvwxyz-", min_size=1, max_size=12)),
        "requirements": {
            "SR1": {"kind": "lane_keeping", "max_cross_track_error": draw(st.floats(0.1, 10))},
            "SR2": {"kind": "no_collision"},
        },
        "bands": draw(band_documents()),
        "levels": {
            "L1": {"trigger": "B1", "protects": ["SR1"], "actions": draw(st.permutations(l1))},
            "L2": {"trigger": "B2", "protects": ["SR1", "SR2"], "actions": l2},
            "L3": {"trigger": "B3", "protects": ["SR1", "SR2"], "actions": l3},
        },
        "actions": {
            "speed_reduction": {
                "max_throttle": sr_throttle,
                "min_brake": draw(st.floats(0.0, 0.45)),
            },
            "emergency_brake": {"max_throttle": 0.0, "min_brake": draw(st.floats(0.5, 1.0))},
        },
        "timing": {
            "warning_after": draw(st.integers(0, 8)),
            "recover_after": draw(st.integers(2, 12)),  # >= 0.5 s at 4 fps
            "stop_speed": draw(st.floats(0.01, 1.0)),
            "fps": 4.0,
            # fail-safe: a fault is the top band (below it, fail_safe_fault is violated)
            "fault_band": "B3",
        },
    }


def guard_specs() -> SearchStrategy[GuardSpec]:
    """Validated v1 specs drawn from :func:`spec_documents`, in the one model.

    >>> from hypothesis import find
    >>> find(guard_specs(), lambda spec: True).levels[2].trigger
    'novelty >= B3'
    """
    return spec_documents().map(lambda doc: to_guard_spec(SpecV1.model_validate(doc)))


def commands() -> SearchStrategy[tuple[float, float, float]]:
    """ADS commands (steer, throttle, brake) in CarRacing's ranges.

    >>> from hypothesis import find
    >>> find(commands(), lambda command: command[2] > 0.5)[2] > 0.5
    True
    """
    st = _st()
    return st.tuples(st.floats(-1, 1), st.floats(0, 1), st.floats(0, 1))


def any_spec_documents() -> SearchStrategy[dict[str, Any]]:
    """Schema-valid spec documents that may break any property: random action sets and
    triggers per level, random parameters and hand-written overrides.

    >>> from hypothesis import find
    >>> sorted(find(any_spec_documents(), lambda doc: True))[-3:]
    ['overrides', 'requirements', 'timing']
    """
    return _st().composite(_draw_any_spec_document)()


def _draw_any_spec_document(draw: DrawFn) -> dict[str, Any]:
    st = _st()
    document = draw(spec_documents())
    actions = list(_ALL_ACTIONS)
    for name in ("L1", "L2", "L3"):
        level = document["levels"][name]
        level["actions"] = draw(st.lists(st.sampled_from(actions), min_size=1, unique=True))
        level["trigger"] = draw(st.sampled_from(["B1", "B2", "B3"]))
    document["actions"]["emergency_brake"]["max_throttle"] = draw(st.sampled_from([0.0, 0.0, 0.2]))
    timing = document["timing"]
    timing["fault_band"] = draw(st.sampled_from(["N", "B1", "B2", "B3", "B3"]))
    zones = ["N", "B1"] + (["B1+"] if "warn" in document["bands"] else []) + ["B2", "B3"]
    states = ["NOMINAL", "L1", "L2", "L3", "DISENGAGED", "MANUAL", "L1.r0", "L2.r0"]
    states += [f"L1.heal{k}" for k in range(1, timing["warning_after"] + 1)]
    states += [f"L2.r{k}" for k in range(timing["recover_after"])]
    document["overrides"] = draw(
        st.lists(
            st.fixed_dictionaries(
                {
                    "from": st.sampled_from(states),
                    "band": st.sampled_from(zones),
                    "to": st.sampled_from(states),
                    "human": st.sampled_from(["none", "takeover", "reengage"]),
                },
                optional={"stopped": st.booleans(), "fault": st.booleans()},
            ),
            max_size=3,
        )
    )
    return document


_ALL_ACTIONS = (
    "self_healing",
    "lane_departure_warning",
    "speed_reduction",
    "emergency_brake",
    "safe_disengagement",
)


# -- spec language v2 --------------------------------------------------------------------------
#: Action ladders of the drawn v2 specs: each rung restricts more in every speed zone.
_V2_LADDERS = (
    ("lane_departure_warning", "speed_reduction", "firm"),
    ("lane_departure_warning", "slow_to", "firm"),
)
#: Frame rate of the drawn v2 specs, and the fewest calm steps a braking level holds there.
_V2_FPS = 8.0
_V2_LEAST = 4


def v2_spec_documents() -> SearchStrategy[dict[str, Any]]:
    """Well-designed v2 spec documents: 1-3 signals (decisive or advisory), 2-4 levels with
    monotone triggers over them (``any``/``all``, optionally anchored to a speed cut), actions
    that climb a ladder (every level more restrictive than the one below in every speed zone),
    recovery bounds that never shrink with the level (braking levels hold at least 0.5 s), and
    a braking, disengaging top level that every decisive signal's top band reaches alone; a
    third of them resume the ADS on evidence (a ``resume:`` rule of at least 0.5 s, its cap
    braking no harder than the top level). The catalogue must hold on every one of them.

    >>> from hypothesis import given, settings
    >>> from deepguard.specs import SpecV2
    >>> @settings(max_examples=5, deadline=None)
    ... @given(v2_spec_documents())
    ... def test(doc):
    ...     assert SpecV2.model_validate(doc).levels[-1].actions[-1] == "safe_disengagement"
    >>> test()
    """
    return _st().composite(_draw_v2_spec_document)()


def _draw_v2_spec_document(draw: DrawFn) -> dict[str, Any]:
    st = _st()
    signals = _draw_v2_signals(draw)
    speed = draw(st.sampled_from([[], [15.0]]))
    levels = _draw_v2_levels(draw, signals, speed)
    document: dict[str, Any] = {
        "spec_version": 2,
        "name": "drawn",
        "requirements": {"R": {"kind": "no_collision"}},
        "signals": signals,
        "vehicle": {"speed_cuts": speed},
        "actions": {
            "firm": {"max_throttle": draw(st.sampled_from([0.0, 0.05])), "min_brake": 0.2},
            "slow_to": {
                "speed_limit": {
                    "target": draw(st.sampled_from([5.0, 10.0])),
                    "brake": 0.1,
                    "hold_throttle": 0.3,
                }
            },
        },
        "levels": levels,
        "timing": {
            "warning_after": draw(st.integers(0, 4)),
            "recover_after": draw(st.integers(_V2_LEAST, 8)),
            "fps": _V2_FPS,
        },
    }
    if draw(st.integers(0, 2)) == 0:  # a third resume the ADS on evidence (issue 22)
        document["resume"] = {
            "after": draw(st.integers(_V2_LEAST, _V2_LEAST + 4)),
            "speed_cap": {
                "target": draw(st.sampled_from([3.0, 8.0, 12.0])),
                "brake": draw(st.sampled_from([0.1, 0.3, 0.5])),
                "hold_throttle": draw(st.sampled_from([0.0, 0.2, 0.5])),
            },
        }
    return document


def _draw_v2_signals(draw: DrawFn) -> dict[str, Any]:
    """1-3 signals ``s0``, ``s1``, ... with 2-3 increasing cut points each, a quarter advisory."""
    st = _st()
    signals = {}
    for k in range(draw(st.integers(1, 3))):
        n_cuts = draw(st.integers(2, 3))
        cuts = sorted(
            draw(st.lists(st.floats(0.01, 5.0), min_size=n_cuts, max_size=n_cuts, unique=True))
        )
        signals[f"s{k}"] = {"cuts": {f"B{i + 1}": c for i, c in enumerate(cuts)}}
        if k > 0 and draw(st.integers(0, 3)) == 0:  # s0 decides: some signal must
            signals[f"s{k}"]["role"] = "advisory"
    return signals


def _draw_v2_trigger(
    draw: DrawFn, signals: dict[str, Any], speed: list[float], below_top: bool = False
) -> Any:
    """A monotone trigger over ``signals``: one band atom, ``any``/``all`` of 1-3 atoms, or
    (with a speed cut) an atom anchored to ``speed > 15``; ``below_top``: atoms name no
    signal's top band (a lower level that the top level's decisive atoms do not shadow)."""
    st = _st()

    def atom() -> str:
        name = draw(st.sampled_from(sorted(signals)))
        bands = sorted(signals[name]["cuts"])
        band = draw(st.sampled_from(bands[:-1] if below_top else bands))
        return f"{name} >= {band}"

    shape = draw(
        st.sampled_from(["atom", "any", "all", "speed"] if speed else ["atom", "any", "all"])
    )
    if shape == "atom":
        return atom()
    if shape == "speed":
        return {"all": [atom(), "speed > 15"]}
    return {shape: [atom() for _ in range(draw(st.integers(1, 3)))]}


def _draw_v2_levels(
    draw: DrawFn, signals: dict[str, Any], speed: list[float]
) -> list[dict[str, Any]]:
    """2-4 levels climbing one of the action ladders (optionally their own, non-decreasing
    ``recover_after``, or latched from some level on), the last one braking and disengaging
    and triggered by the top band of every decisive signal."""
    st = _st()
    n_levels = draw(st.integers(2, 4))
    ladder = draw(st.sampled_from(_V2_LADDERS))
    healing: list[str] = ["self_healing"] if draw(st.booleans()) else []
    latched_from = draw(st.integers(1, n_levels + 3))
    bounds = sorted(
        draw(st.lists(st.integers(_V2_LEAST, 8), min_size=n_levels - 1, max_size=n_levels - 1))
    )
    levels = []
    for k in range(n_levels - 1):
        level: dict[str, Any] = {
            "name": f"l{k + 1}",
            "trigger": _draw_v2_trigger(draw, signals, speed, below_top=True),
            "protects": ["R"],
            "actions": healing + list(ladder[: k + 1]),
        }
        if k + 1 >= latched_from:
            level["latched"] = True
        else:
            level["recover_after"] = bounds[k]
        levels.append(level)
    decisive = [
        f"{name} >= {list(signal['cuts'])[-1]}"
        for name, signal in signals.items()
        if signal.get("role") != "advisory"
    ]
    top = {
        "name": "top",
        "trigger": {"any": [_draw_v2_trigger(draw, signals, speed), *decisive]},
        "protects": ["R"],
        "actions": healing
        + list(ladder[: n_levels - 1])
        + ["emergency_brake", "safe_disengagement"],
    }
    return [*levels, top]
