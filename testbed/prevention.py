"""Table 5 from recorded runs: what a guard made of the misbehaviours of the same runs driven
unguarded (same seeds and ramps), what it cost in the runs the unguarded ADS survived
(needless stops and edits, autonomous distance), and in nominal runs (warnings and edits per
km); plus the check that no command was edited without cause. :mod:`.tables` re-exports all.

Logs are the columns of a run log (:func:`deepguard.testbed.recording.read_run`).

>>> log = {"state": np.array(["NOMINAL", "L1.r0"]), "band": np.array(["N", "B1"]),
...        "intervened": np.array([0, 1]), "mode": np.array(["auto", "auto"])}
>>> edits_without_cause(log, recover_after=25)
0
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import CampaignConfig
from .results import PreventionRow

Log = Mapping[str, np.ndarray]

#: A run-log band that is no alarm (``nan``/empty: no verdict that step).
_QUIET_BANDS = ("N", "nan", "")

#: Driving modes in which the ADS no longer drives: the guard stopped the car / handed over.
_HANDED_OVER = ("disengaged", "manual")


def quiet_band(band: str) -> bool:
    """Whether a logged band is no alarm: ``N`` (or no verdict) for a v1 guard, every signal at
    ``N`` for a v2 guard (``novelty=N cte=N``).

    >>> quiet_band("N"), quiet_band("novelty=N cte=N"), quiet_band("novelty=B1 cte=N")
    (True, True, False)
    """
    if band in _QUIET_BANDS:
        return True
    parts = band.split()
    return bool(parts) and all("=" in p and p.endswith("=N") for p in parts)


def edits_without_cause(
    log: Log, recover_after: int, latched_states: tuple[str, ...] = ("L3", "DISENGAGED")
) -> int:
    """Steps whose command was edited although no non-nominal verdict came since the last
    NOMINAL state (for the recovering levels: within ``recover_after`` steps; states in
    ``latched_states`` are left only by a human event). A hand-back from manual mode (the
    re-engage, under a ``resume:`` rule the resume into its capped states) counts as a cause
    like a non-nominal verdict: the guard holds its level, and the rule's cap, for up to
    ``recover_after`` steps after it. Must be 0.

    >>> log = {"state": ["MANUAL", "slow.resumed.r0", "slow.resumed.r1"], "band": ["N"] * 3,
    ...        "intervened": [0, 1, 1], "mode": ["manual", "auto", "auto"]}
    >>> edits_without_cause(log, recover_after=25), edits_without_cause(log, recover_after=0)
    (0, 1)
    """
    bad = 0
    last_alarm = -(10**9)
    since_nominal_alarm = False
    was_manual = False
    for i in range(len(log["state"])):
        state = str(log["state"][i])
        band = str(log["band"][i])
        quiet = quiet_band(band)
        manual = str(log["mode"][i]) == "manual"
        if not quiet or (was_manual and not manual):
            last_alarm, since_nominal_alarm = i, True
        was_manual = manual
        if state == "NOMINAL":
            since_nominal_alarm = False
        if int(log["intervened"][i]) and not manual:
            latched = state in latched_states
            if not since_nominal_alarm and quiet:
                bad += 1
            elif not latched and i - last_alarm > recover_after:
                bad += 1
    return bad


def _flag(log: Log, column: str) -> np.ndarray:
    """A 0/1 (or boolean) log column as booleans; an empty cell is False."""
    return np.nan_to_num(np.asarray(log[column], float)).astype(bool)


def guard_stops(log: Log, stop_speed: float) -> np.ndarray:
    """Per step of a guarded run: whether the guard brought the car to rest or handed it over
    — the mode is ``disengaged`` or ``manual``, or a hand-over is requested, or the guard
    edited the command to brake (``edited_brake`` > 0) with the car at ``stop_speed`` or
    slower.

    >>> log = {"mode": np.array(["auto", "auto", "auto", "manual"]),
    ...        "handover": np.array([0, 0, 0, 0]), "intervened": np.array([0, 1, 1, 0]),
    ...        "edited_brake": np.array([0.0, 0.8, 0.8, 0.0]),
    ...        "speed": np.array([12.0, 6.0, 0.4, 0.0])}
    >>> guard_stops(log, stop_speed=0.5).tolist()
    [False, False, True, True]
    """
    modes = np.asarray(log["mode"]).astype(str)
    braking = np.nan_to_num(np.asarray(log["edited_brake"], float)) > 0
    at_rest = np.asarray(log["speed"], float) <= stop_speed
    braked_to_rest = _flag(log, "intervened") & braking & at_rest
    return np.isin(modes, _HANDED_OVER) | _flag(log, "handover") | braked_to_rest


def _pct(a: int, b: int) -> float:
    return 100.0 * a / b if b else float("nan")


def _per(a: float, b: float) -> float:
    return a / b if b else float("nan")


def _distance_m(log: Log, fps: float, where: np.ndarray | None = None) -> float:
    speed = np.asarray(log["speed"], float)
    return float(np.nansum(speed if where is None else speed[where]) / fps)


def _episodes(flags: np.ndarray) -> int:
    flags = np.asarray(flags, bool)
    return int(np.sum(flags & ~np.concatenate([[False], flags[:-1]])))


def _misbehaviour_columns(
    unguarded: Sequence[Log], guarded: Sequence[Log], predicted: Sequence[bool], half: int
) -> dict[str, Any]:
    """The columns about the misbehaviours of the unguarded runs and what the paired guarded
    runs made of them."""
    n = dict.fromkeys(("events", "predicted", "prevented", "on_road", "handover", "any"), 0)
    for u_log, g_log, pred in zip(unguarded, guarded, predicted):
        g_onsets = np.flatnonzero(np.asarray(g_log["misbehaviour"], int))
        modes = np.asarray(g_log["mode"]).astype(str)
        for m in np.flatnonzero(np.asarray(u_log["misbehaviour"], int)):
            n["events"] += 1
            n["predicted"] += bool(pred)
            lo, hi = max(0, m - half), m + half
            if np.any((g_onsets >= lo) & (g_onsets <= hi)):
                continue
            n["any"] += 1
            if pred:
                n["prevented"] += 1
                handed_over = np.any(np.isin(modes[lo : hi + 1], _HANDED_OVER))
                n["handover" if handed_over else "on_road"] += 1
    return {
        "misbehaviours": n["events"],
        "predicted_pct": _pct(n["predicted"], n["events"]),
        "prevented_pct": _pct(n["prevented"], n["predicted"]),
        "prevented_of_all_pct": _pct(n["any"], n["events"]),
        "prevented_on_road_pct": _pct(n["on_road"], n["predicted"]),
        "prevented_by_handover_pct": _pct(n["handover"], n["predicted"]),
        "not_prevented_pct": _pct(n["predicted"] - n["prevented"], n["predicted"]),
    }


def _survivor_columns(
    unguarded: Sequence[Log],
    guarded: Sequence[Log],
    near_miss_cte: float,
    stop_speed: float,
    fps: float,
) -> dict[str, Any]:
    """The columns about the anomalous runs the unguarded ADS survived."""
    survivors = near = stopped = stopped_clear = edited = 0
    auto_m = unguarded_m = 0.0
    for u_log, g_log in zip(unguarded, guarded):
        if np.any(np.asarray(u_log["misbehaviour"], int)):
            continue
        survivors += 1
        cte = np.nan_to_num(np.abs(np.asarray(u_log["cte"], float)))
        is_near = float(np.max(cte, initial=0.0)) >= near_miss_cte
        stop = bool(np.any(guard_stops(g_log, stop_speed)))
        near += is_near
        stopped += stop
        stopped_clear += stop and not is_near
        edited += bool(np.any(np.asarray(g_log["level"], int) >= 2))
        auto = np.asarray(g_log["mode"]).astype(str) == "auto"
        auto_m += _distance_m(g_log, fps, auto)
        unguarded_m += _distance_m(u_log, fps)
    return {
        "survivors": survivors,
        "near_miss_survivors": near,
        "needless_stop_pct": _pct(stopped, survivors),
        "needless_stop_clear_pct": _pct(stopped_clear, survivors - near),
        "needless_edit_pct": _pct(edited, survivors),
        "autonomous_distance_share": _per(auto_m, unguarded_m) if survivors else None,
    }


def _nominal_columns(nominal_guarded: Sequence[Log], fps: float) -> dict[str, Any]:
    """The columns about the nominal guarded runs: distance, edit and warning episodes."""
    km = sum(_distance_m(log, fps) for log in nominal_guarded) / 1000.0
    edits = sum(_episodes(_flag(log, "intervened")) for log in nominal_guarded)
    warnings = sum(_episodes(_flag(log, "warning")) for log in nominal_guarded)
    return {
        "nominal_km": km,
        "nominal_interventions_per_km": _per(edits, km),
        "nominal_edits_per_km": _per(edits, km),
        "nominal_warnings_per_km": _per(warnings, km),
    }


@dataclass(frozen=True)
class PreventionRuns:
    """The run logs one Table 5 row is computed from: the anomalous runs driven ``unguarded``
    and ``guarded`` (paired by position: same seed and ramp), whether the guard replayed along
    each unguarded run left level 0 (``predicted``), and the ``nominal_guarded`` runs.

    >>> quiet = {"misbehaviour": np.zeros(3, int)}
    >>> runs = PreventionRuns([quiet, quiet], [quiet, quiet], [True, False])
    >>> len(runs.select([1]).unguarded), runs.select([1]).predicted
    (1, [False])
    """

    unguarded: Sequence[Log]
    guarded: Sequence[Log]
    predicted: Sequence[bool]
    nominal_guarded: Sequence[Log] = ()

    def select(self, indices: Sequence[int]) -> PreventionRuns:
        """The anomalous runs at ``indices`` (in that order), with every nominal guarded run."""
        return PreventionRuns(
            unguarded=[self.unguarded[i] for i in indices],
            guarded=[self.guarded[i] for i in indices],
            predicted=[self.predicted[i] for i in indices],
            nominal_guarded=self.nominal_guarded,
        )


@dataclass(frozen=True)
class PreventionCriteria:
    """How Table 5 judges the runs of one guard: its ``spec`` name (the rows' ``spec``), its
    ``recover_after`` and ``latched_states`` (:func:`edits_without_cause`), its
    ``stop_speed`` (:func:`guard_stops`) and ``near_miss_cte``: the |cross-track error| from
    which an unguarded survivor is a near miss.

    >>> PreventionCriteria("deepguard-aware", 25, near_miss_cte=2.0, stop_speed=0.5).latched_states
    ('L3', 'DISENGAGED')
    """

    spec: str
    recover_after: int
    near_miss_cte: float
    stop_speed: float
    latched_states: tuple[str, ...] = ("L3", "DISENGAGED")


def prevention_row(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    runs: PreventionRuns,
    criteria: PreventionCriteria,
    *,
    anomaly: str = "all",
) -> PreventionRow:
    """Table 5 for one ADS × guard ``criteria.spec`` × detector from ``runs`` (``anomaly``:
    which anomalies they cover).

    - A misbehaviour of the unguarded run (at step m) is *prevented* when the guarded run has
      none within the anomaly window around m; *by hand-over* when the guarded run was in mode
      DISENGAGED/MANUAL somewhere in that stretch, *on the road* otherwise. ``predicted_pct``:
      of the misbehaviours, those of ``runs.predicted`` runs; ``prevented_pct`` and its split
      count the predicted misbehaviours, ``prevented_of_all_pct`` every prevented
      misbehaviour (predicted or not) over all misbehaviours.
    - A *survivor* is an anomalous run whose unguarded run has no misbehaviour; a *near miss*
      when the largest |cross-track error| of that unguarded run reaches ``near_miss_cte``.
    - A *guard stop* (:func:`guard_stops`) at ``stop_speed``. ``needless_stop_pct``:
      survivors whose guarded run has a guard stop / survivors; ``needless_stop_clear_pct``:
      the same over the survivors that are not near misses. ``needless_edit_pct``: survivors
      whose guarded car was slowed or stopped (level ≥ 2) / survivors.
    - ``autonomous_distance_share``: over the survivors, the distance the guarded car drove in
      mode ``auto`` (speed / fps summed) / the distance of the unguarded runs; None without
      survivors.
    - Nominal guarded runs: ``nominal_edits_per_km`` (= ``nominal_interventions_per_km``)
      counts episodes of edited commands, ``nominal_warnings_per_km`` rising edges of the
      ``warning`` column, per km driven; ``edits_without_cause`` sums
      :func:`edits_without_cause` over every guarded run.

    >>> quiet = {"misbehaviour": np.zeros(50, int), "cte": np.zeros(50),
    ...          "level": np.zeros(50, int), "mode": np.array(["auto"] * 50),
    ...          "speed": np.full(50, 10.0), "handover": np.zeros(50, int),
    ...          "intervened": np.zeros(50, int), "edited_brake": np.zeros(50),
    ...          "state": np.array(["NOMINAL"] * 50), "band": np.array(["N"] * 50)}
    >>> row = prevention_row(CampaignConfig(), "dave2", "vae",
    ...                      PreventionRuns([quiet], [quiet], [False]),
    ...                      PreventionCriteria("deepguard-aware", 25, 2.0, 0.5))
    >>> row.survivors, row.needless_stop_pct, row.autonomous_distance_share
    (1, 0.0, 1.0)
    """
    fps = cfg.protocol.fps
    half = cfg.protocol.frames(cfg.protocol.anomaly_seconds)
    c = criteria
    uncaused = sum(
        edits_without_cause(log, c.recover_after, c.latched_states)
        for log in [*runs.guarded, *runs.nominal_guarded]
    )
    return PreventionRow(
        ads=ads,
        detector=detector,
        spec=c.spec,
        anomaly=anomaly,
        **_misbehaviour_columns(runs.unguarded, runs.guarded, runs.predicted, half),
        **_survivor_columns(runs.unguarded, runs.guarded, c.near_miss_cte, c.stop_speed, fps),
        **_nominal_columns(runs.nominal_guarded, fps),
        edits_without_cause=uncaused,
    )


def prevention_rows_per_anomaly(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    runs: PreventionRuns,
    criteria: PreventionCriteria,
    *,
    labels: Sequence[str],
) -> list[PreventionRow]:
    """The ``anomaly="all"`` row of :func:`prevention_row`, then one row per anomaly label
    (``labels``: each anomalous run's label, in the order of ``runs.unguarded``) over that
    label's runs and every nominal guarded run.

    >>> quiet = {"misbehaviour": np.zeros(50, int), "cte": np.zeros(50),
    ...          "level": np.zeros(50, int), "mode": np.array(["auto"] * 50),
    ...          "speed": np.full(50, 10.0), "handover": np.zeros(50, int),
    ...          "intervened": np.zeros(50, int), "edited_brake": np.zeros(50),
    ...          "state": np.array(["NOMINAL"] * 50), "band": np.array(["N"] * 50)}
    >>> rows = prevention_rows_per_anomaly(
    ...     CampaignConfig(), "dave2", "vae", PreventionRuns([quiet] * 2, [quiet] * 2, [False] * 2),
    ...     PreventionCriteria("deepguard-aware", 25, 2.0, 0.5), labels=["fog@1", "rain@1"])
    >>> [(row.anomaly, row.survivors) for row in rows]
    [('all', 2), ('fog@1', 1), ('rain@1', 1)]
    """
    pairs = (labels, runs.unguarded, runs.guarded, runs.predicted)
    if len({len(seq) for seq in pairs}) != 1:
        raise ValueError("labels, unguarded, guarded and predicted must pair up one per run")
    rows = [prevention_row(cfg, ads, detector, runs, criteria)]
    for label in dict.fromkeys(labels):
        mine = [i for i, lab in enumerate(labels) if lab == label]
        rows.append(prevention_row(cfg, ads, detector, runs.select(mine), criteria, anomaly=label))
    return rows
