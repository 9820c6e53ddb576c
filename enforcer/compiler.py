"""Compile a guard spec into an explicit enforcer automaton.

States:

* ``NOMINAL`` — no guard active, the ADS command passes unchanged;
* ``L1.heal1 … L1.healW`` — self-healing: a B1 transient is tolerated for
  ``timing.warning_after`` steps without any actuation change (only while the score stays
  below ``bands.warn``);
* ``L1.r0 … L1.r(R-1)``, ``L2.r0 …`` — the level is active; ``rk`` counts consecutive nominal
  steps towards ``timing.recover_after`` (self-healing levels de-escalate to NOMINAL after R);
* ``L3`` — emergency braking (latched: no self-healing back into driving);
* ``DISENGAGED`` — stopped, brake held, hand-over requested; left only by a human event;
* ``MANUAL`` — the human drives; the enforcer passes the command through until re-engaged.

The output of every transition is the edit of its target state, so a band is reacted to in the
same step it is read. ``overrides`` in the spec replace individual transitions afterwards.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> [s.name for s in automaton.states][:3], len(automaton.states)
(['NOMINAL', 'L1.heal1', 'L1.heal2'], 59)
"""

from __future__ import annotations

from deepguard.specs import WARN_ZONE, Level, Spec, SpecError, SpecV2

from .automaton import Automaton, StateInfo, make_alphabet
from .edits import IDENTITY, Edit

_BAND_NUMBER = {"N": 0, "B1": 1, WARN_ZONE: 1, "B2": 2, "B3": 3}


def level_edit(spec: Spec, level: Level) -> Edit:
    """The edit a level applies once all of its actions are active.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> spec = load_spec(shipped_spec_path())
    >>> level_edit(spec, spec.levels.L2).describe()
    'throttle<=0.05, warning'
    """
    edit = IDENTITY
    if "lane_departure_warning" in level.actions:
        edit = edit.join(Edit(warning=True))
    if "speed_reduction" in level.actions:
        p = spec.actions.speed_reduction
        edit = edit.join(Edit(max_throttle=p.max_throttle, min_brake=p.min_brake))
    if "emergency_brake" in level.actions:
        p = spec.actions.emergency_brake
        edit = edit.join(Edit(max_throttle=p.max_throttle, min_brake=p.min_brake))
    return edit


def zone_levels(spec: Spec) -> tuple[int, ...]:
    """The level each zone asks for: the highest level whose trigger is that band, else the
    level of the band below (a band no level names inherits)."""
    levels = spec.levels
    by_band: dict[int, int] = {}
    for number in (1, 2, 3):
        band = _BAND_NUMBER[levels.by_number(number).trigger]
        by_band[band] = max(by_band.get(band, 0), number)
    result = []
    current = 0
    for band in (0, 1, 2, 3):
        current = by_band.get(band, current)
        by_band[band] = current
    for zone in spec.bands.zones:
        result.append(by_band[_BAND_NUMBER[zone]])
    return tuple(result)


class _Builder:
    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.zones = spec.bands.zones
        self.zone_level = zone_levels(spec)
        self.fault_zone = self.zones.index(spec.timing.fault_band)
        self.warn_zone = self.zones.index(WARN_ZONE) if WARN_ZONE in self.zones else None
        t = spec.timing
        self.recover = t.recover_after
        l1 = spec.levels.L1
        self.heal_steps = t.warning_after if "self_healing" in l1.actions else 0
        self.heals = {n: "self_healing" in spec.levels.by_number(n).actions for n in (1, 2)}
        self.disengages = "safe_disengagement" in spec.levels.L3.actions
        self.states: list[StateInfo] = [StateInfo("NOMINAL", 0, "auto")]
        self.states += [StateInfo(f"L1.heal{k}", 1, "auto") for k in range(1, self.heal_steps + 1)]
        for n in (1, 2):
            self.states += [StateInfo(f"L{n}.r{k}", n, "auto") for k in range(self.recover)]
        self.states.append(StateInfo("L3", 3, "auto"))
        if self.disengages:
            self.states.append(StateInfo("DISENGAGED", 3, "disengaged"))
        self.states.append(StateInfo("MANUAL", 0, "manual"))
        self.names = {s.name for s in self.states}
        levels = spec.levels
        self.edits = {
            "NOMINAL": IDENTITY,
            "MANUAL": IDENTITY,
            "L3": level_edit(spec, levels.L3),
            "DISENGAGED": level_edit(spec, levels.L3).join(Edit(handover=True)),
        }
        for k in range(1, self.heal_steps + 1):
            self.edits[f"L1.heal{k}"] = IDENTITY
        for n in (1, 2):
            for k in range(self.recover):
                self.edits[f"L{n}.r{k}"] = level_edit(spec, levels.by_number(n))

    def target(self, state: StateInfo, zone: int, stopped: bool, human: str) -> str:
        name = state.name
        if human == "takeover":
            return "MANUAL"
        if state.mode in ("manual", "disengaged"):
            return "NOMINAL" if human == "reengage" and zone == 0 else name
        if name == "L3":
            return "DISENGAGED" if stopped and self.disengages else "L3"
        wanted = self.zone_level[zone]
        if wanted == 3:
            return "L3"
        if wanted == 2 or state.level == 2 and wanted == 1:
            return "L2.r0"
        if wanted == 1:
            healable = zone != self.warn_zone and self.heal_steps > 0
            if name == "NOMINAL":
                return "L1.heal1" if healable else "L1.r0"
            if name.startswith("L1.heal"):
                k = int(name.removeprefix("L1.heal"))
                return f"L1.heal{k + 1}" if healable and k < self.heal_steps else "L1.r0"
            return "L1.r0"
        # nominal band: stay, heal back, or count towards recovery
        if name == "NOMINAL" or name.startswith("L1.heal"):
            return "NOMINAL"
        level, counter = name.split(".r")
        if not self.heals[state.level]:
            return f"{level}.r0"
        k = int(counter) + 1
        return "NOMINAL" if k >= self.recover else f"{level}.r{k}"

    def resolve_state(self, name: str, loc: tuple[str | int, ...]) -> list[str]:
        if name in ("L1", "L2"):
            matches = [s.name for s in self.states if s.name.startswith(f"{name}.")]
        else:
            matches = [name] if name in self.names else []
        if not matches:
            raise SpecError(
                f"no state {name!r} in the compiled automaton "
                f"(states: {', '.join(sorted(self.names))})",
                loc=loc,
            )
        return matches

    def build(self) -> Automaton:
        alphabet = make_alphabet(len(self.zones))
        targets: dict[tuple[str, int], str] = {}
        for state in self.states:
            for index, sym in enumerate(alphabet):
                zone = max(sym.zone, self.fault_zone) if sym.fault else sym.zone
                targets[state.name, index] = self.target(state, zone, sym.stopped, sym.human)
        for i, override in enumerate(self.spec.overrides):
            sources = self.resolve_state(override.from_, ("overrides", i, "from"))
            to = override.to
            if to in ("L1", "L2"):
                to = f"{to}.r0"
            self.resolve_state(to, ("overrides", i, "to"))
            band = self.zones.index(override.band)
            for index, sym in enumerate(alphabet):
                if (
                    sym.zone == band
                    and sym.human == override.human
                    and override.fault in (None, sym.fault)
                    and override.stopped in (None, sym.stopped)
                ):
                    for src in sources:
                        targets[src, index] = to
        edges = []
        for (src, index), dst in targets.items():
            sym = alphabet[index]
            edit = self.edits[dst]
            edges.append((src, index, dst, edit, self.reason(src, sym, dst, edit)))
        return Automaton(
            spec=self.spec,
            zones=self.zones,
            zone_level=self.zone_level,
            fault_zone=self.fault_zone,
            states=tuple(self.states),
            alphabet=alphabet,
            edges=tuple(edges),
        )

    def reason(self, src: str, sym: object, dst: str, edit: Edit) -> str:
        zone, stopped, human, fault = sym  # type: ignore[misc]
        band = self.zones[zone]
        if fault:
            band += f" (monitor fault -> {self.spec.timing.fault_band})"
        extra = "" if human == "none" else f", human {human}"
        extra += ", stopped" if stopped else ""
        return f"{band}{extra}: {src} -> {dst}: {edit.describe()}"


def compile_spec(spec: Spec | SpecV2) -> Automaton:
    """Compile a validated spec into its enforcer :class:`Automaton`.

    A v2 spec goes to :func:`~deepguard.enforcer.compiler_v2.compile_v2` (an
    :class:`~deepguard.enforcer.compiler_v2.AutomatonV2`); a v1 spec is compiled here, exactly
    as before v2 existed. Raises :class:`~deepguard.specs.SpecError` when an override names a
    state the machine does not have.
    """
    if isinstance(spec, SpecV2):
        from .compiler_v2 import compile_v2

        return compile_v2(spec)
    return _Builder(spec).build()
