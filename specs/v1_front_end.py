"""The v1 front end: a ``spec_version: 1`` document translated into the one guard model.

The translation (docs/spec-language.md §9):

* the score becomes one signal, ``novelty``, with v1's bands as its cuts (``B1``, the warning
  cut ``B1+`` when ``bands.warn`` is given, ``B2``, ``B3``; same scale) and
  ``timing.fault_band`` as its ``fault_band``; ``fault_level: NOMINAL`` (a fault demands what
  its fault band demands, as in v1);
* the levels keep their names ``L1``/``L2``/``L3``, protects and actions. v1's trigger rule —
  a band demands the highest level it names, a band no level names inherits the level of the
  band below — becomes ``novelty >= BAND`` triggers when the demand grows with the band, and
  exact band ranges (``novelty >= X`` and ``novelty < Y``) otherwise;
* L1/L2 without ``self_healing`` never recover in v1: they become ``latched``; the warning cut
  becomes the first level's ``heal_unless: novelty in [B1+, B2)``;
* ``speed_reduction`` / ``emergency_brake`` become actions with v1's parameters; ``stop_speed``
  the vehicle's stop speed (one speed cut: stopped or moving);
* ``overrides`` become overrides over the ``novelty`` band; one that matches v1's monitor-fault
  symbol (band ``N``, ``fault`` true or unset) also matches the faulted reading. (v1 also had
  fault symbols with a band above ``N``, from a faulted command or speed; the one model reads
  those as the faulted signal, or as the band when it lies above the fault band.)

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path("deepguard"))
>>> spec.spec_version, spec.signal_names, [lv.name for lv in spec.levels]
(1, ('novelty',), ['L1', 'L2', 'L3'])
>>> [lv.trigger for lv in spec.levels]
['novelty >= B1', 'novelty >= B2', 'novelty >= B3']
"""

from __future__ import annotations

from typing import Any

from .core import NO_FAULT_FLOOR, GuardSpec
from .v1 import WARN_ZONE, SpecV1

#: The signal a v1 spec reads (the camera monitor's score in the testbed).
V1_SIGNAL = "novelty"
_RANK = {"N": 0, "B1": 1, WARN_ZONE: 1, "B2": 2, "B3": 3}


def v1_zone_levels(doc: SpecV1) -> tuple[int, ...]:
    """The level each v1 zone demands: the highest level whose trigger is that band, else the
    level of the band below.

    >>> from deepguard.specs.v1 import SpecV1
    >>> import yaml
    >>> from deepguard.specs import shipped_spec_path
    >>> v1_zone_levels(SpecV1.model_validate(yaml.safe_load(shipped_spec_path().read_text())))
    (0, 1, 1, 2, 3)
    """
    by_band: dict[int, int] = {}
    for number in (1, 2, 3):
        band = _RANK[doc.levels.by_number(number).trigger]
        by_band[band] = max(by_band.get(band, 0), number)
    current = 0
    for band in (0, 1, 2, 3):
        current = by_band.get(band, current)
        by_band[band] = current
    return tuple(by_band[_RANK[zone]] for zone in doc.bands.zones)


def _exact(zones: tuple[str, ...], members: list[int]) -> Any:
    """A condition that holds exactly on the zone indices ``members`` (runs of zones)."""
    runs: list[tuple[int, int]] = []
    for z in members:
        if runs and runs[-1][1] == z:
            runs[-1] = (runs[-1][0], z + 1)
        else:
            runs.append((z, z + 1))
    parts: list[Any] = []
    for low, high in runs:
        atoms = [f"{V1_SIGNAL} >= {zones[low]}"]
        if high < len(zones):
            atoms.append(f"{V1_SIGNAL} < {zones[high]}")
        parts.append(atoms[0] if len(atoms) == 1 else {"all": atoms})
    if not parts:  # a level no band demands: a trigger that never holds
        return {"all": [f"{V1_SIGNAL} >= {zones[-1]}", f"{V1_SIGNAL} < {zones[-1]}"]}
    return parts[0] if len(parts) == 1 else {"any": parts}


def _triggers(doc: SpecV1) -> list[Any]:
    zones = doc.bands.zones
    wanted = v1_zone_levels(doc)
    if all(a <= b for a, b in zip(wanted, wanted[1:])):
        return [
            f"{V1_SIGNAL} >= {zones[next(z for z, lv in enumerate(wanted) if lv >= n)]}"
            for n in (1, 2, 3)
        ]
    return [_exact(zones, [z for z, lv in enumerate(wanted) if lv == n]) for n in (1, 2, 3)]


def _levels(doc: SpecV1) -> list[dict[str, Any]]:
    zones = doc.bands.zones
    levels = []
    for number, trigger in enumerate(_triggers(doc), 1):
        level = doc.levels.by_number(number)
        entry: dict[str, Any] = {
            "name": f"L{number}",
            "trigger": trigger,
            "protects": list(level.protects),
            "actions": list(level.actions),
            "description": level.description,
        }
        if number < 3 and "self_healing" not in level.actions:
            entry["latched"] = True
        if number == 1 and WARN_ZONE in zones:
            entry["heal_unless"] = _exact(zones, [zones.index(WARN_ZONE)])
        levels.append(entry)
    return levels


def _state(doc: SpecV1, name: str) -> str:
    """A v1 state name in the translated machine (a latched level has one state)."""
    for number in (1, 2):
        level = doc.levels.by_number(number)
        if name.startswith(f"L{number}.r") and "self_healing" not in level.actions:
            return f"L{number}"  # v1's counter states of a level that never recovers: all alike
    return name


def _overrides(doc: SpecV1) -> list[dict[str, Any]]:
    zones = doc.bands.zones
    fault_zone = zones.index(doc.timing.fault_band)
    result = []
    for override in doc.overrides:
        base = {
            "from": _state(doc, override.from_),
            "to": _state(doc, override.to),
            "human": override.human,
            **({} if override.stopped is None else {"stopped": override.stopped}),
        }
        band = zones.index(override.band)
        if override.fault is not True or band > fault_zone:
            result.append({**base, "bands": {V1_SIGNAL: override.band}})
        if override.fault is not False and band == 0:
            result.append({**base, "bands": {V1_SIGNAL: "fault"}})
    return result


def to_guard_spec(doc: SpecV1) -> GuardSpec:
    """The one-model form of a v1 document (see the module docstring)."""
    bands = doc.bands
    cuts = {"B1": bands.B1}
    if bands.warn is not None:
        cuts[WARN_ZONE] = bands.warn
    cuts |= {"B2": bands.B2, "B3": bands.B3}
    timing = doc.timing
    signal: dict[str, Any] = {"scale": bands.scale, "cuts": cuts}
    if timing.fault_band != "B3":
        signal["fault_band"] = timing.fault_band
    params = doc.actions
    return GuardSpec.model_validate(
        {
            "spec_version": 1,
            "name": doc.name,
            "description": doc.description,
            "requirements": {k: v.model_dump() for k, v in doc.requirements.items()},
            "signals": {V1_SIGNAL: signal},
            "vehicle": {"stop_speed": timing.stop_speed},
            "actions": {
                "speed_reduction": params.speed_reduction.model_dump(),
                "emergency_brake": params.emergency_brake.model_dump(),
            },
            "levels": _levels(doc),
            "fault_level": NO_FAULT_FLOOR,
            "timing": {
                "warning_after": timing.warning_after,
                "recover_after": timing.recover_after,
                "fps": timing.fps,
            },
            "overrides": _overrides(doc),
        }
    )


_V1_FIELDS = {
    "fault_level": "timing.fault_band",
    f"signals.{V1_SIGNAL}.fault_band": "timing.fault_band",
    f"signals.{V1_SIGNAL}.cuts": "bands",
    "vehicle.stop_speed": "timing.stop_speed",
}


def source_field(spec: GuardSpec, field: str) -> str:
    """The field of the user's own document that a field of the one model comes from: for a
    v1 spec, ``levels.2.actions`` is ``levels.L3.actions`` and a signal's fault band is
    ``timing.fault_band``; a v2 field is itself.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> source_field(load_spec(shipped_spec_path()), "levels.2.actions")
    'levels.L3.actions'
    """
    if spec.spec_version != 1:
        return field
    if field in _V1_FIELDS:
        return _V1_FIELDS[field]
    parts = field.split(".")
    if parts[0] == "levels" and len(parts) > 1 and parts[1].isdigit():
        parts[1] = f"L{int(parts[1]) + 1}"
    return ".".join(parts)
