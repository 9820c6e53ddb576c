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
    ``latched_states`` are left only by a human event). Must be 0."""
    bad = 0
    last_alarm = -(10**9)
    since_nominal_alarm = False
    for i in range(len(log["state"])):
        state = str(log["state"][i])
        band = str(log["band"][i])
        quiet = quiet_band(band)
        if not quiet:
            last_alarm, since_nominal_alarm = i, True
        if state == "NOMINAL":
            since_nominal_alarm = False
        if int(log["intervened"][i]) and str(log["mode"][i]) != "manual":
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


def prevention_row(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    unguarded: Sequence[Log],
    guarded: Sequence[Log],
    nominal_guarded: Sequence[Log],
    predicted: Sequence[bool],
    recover_after: int,
    *,
    spec: str,
    anomaly: str = "all",
    near_miss_cte: float,
    stop_speed: float,
    latched_states: tuple[str, ...] = ("L3", "DISENGAGED"),
) -> PreventionRow:
    """Table 5 for one ADS × guard ``spec`` × detector from paired unguarded / guarded
    anomalous runs (``anomaly``: which anomalies they cover) and the nominal guarded runs.

    - A misbehaviour of the unguarded run (at step m) is *prevented* when the guarded run has
      none within the anomaly window around m; *by hand-over* when the guarded run was in mode
      DISENGAGED/MANUAL somewhere in that stretch, *on the road* otherwise. ``predicted``:
      whether the guard, replayed along each unguarded run, left level 0; ``prevented_pct`` and its
      split count the predicted misbehaviours, ``prevented_of_all_pct`` every prevented
      misbehaviour (predicted or not) over all misbehaviours.
    - A *survivor* is an anomalous run whose unguarded run has no misbehaviour; a *near miss*
      when the largest |cross-track error| of that unguarded run reaches ``near_miss_cte``.
    - A *guard stop* (:func:`guard_stops`): a step of the guarded run in mode DISENGAGED or
      MANUAL, or with a hand-over, or where the guard edited the command to brake with the car
      at ``stop_speed`` or slower. ``needless_stop_pct``: survivors whose guarded run has a
      guard stop / survivors; ``needless_stop_clear_pct``: the same over the survivors that are
      not near misses. ``needless_edit_pct``: survivors whose guarded car was slowed or stopped
      (level ≥ 2) / survivors.
    - ``autonomous_distance_share``: over the survivors, the distance the guarded car drove in
      mode ``auto`` (speed / fps summed) / the distance of the unguarded runs; None without
      survivors.
    - Nominal guarded runs: ``nominal_edits_per_km`` (= ``nominal_interventions_per_km``)
      counts episodes of edited commands, ``nominal_warnings_per_km`` rising edges of the
      ``warning`` column, per km driven; ``edits_without_cause`` sums
      :func:`edits_without_cause` over every guarded run.
    """
    fps = cfg.protocol.fps
    half = cfg.protocol.frames(cfg.protocol.anomaly_seconds)
    uncaused = sum(
        edits_without_cause(log, recover_after, latched_states)
        for log in [*guarded, *nominal_guarded]
    )
    return PreventionRow(
        ads=ads,
        detector=detector,
        spec=spec,
        anomaly=anomaly,
        **_misbehaviour_columns(unguarded, guarded, predicted, half),
        **_survivor_columns(unguarded, guarded, near_miss_cte, stop_speed, fps),
        **_nominal_columns(nominal_guarded, fps),
        edits_without_cause=uncaused,
    )


def prevention_rows_per_anomaly(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    unguarded: Sequence[Log],
    guarded: Sequence[Log],
    nominal_guarded: Sequence[Log],
    predicted: Sequence[bool],
    recover_after: int,
    *,
    labels: Sequence[str],
    spec: str,
    near_miss_cte: float,
    stop_speed: float,
    latched_states: tuple[str, ...] = ("L3", "DISENGAGED"),
) -> list[PreventionRow]:
    """The ``anomaly="all"`` row of :func:`prevention_row`, then one row per anomaly label
    (``labels``: each anomalous run's label, in the order of ``unguarded``) over that label's
    runs and every nominal guarded run."""
    if not len(labels) == len(unguarded) == len(guarded) == len(predicted):
        raise ValueError("labels, unguarded, guarded and predicted must pair up one per run")
    common = {
        "spec": spec,
        "near_miss_cte": near_miss_cte,
        "stop_speed": stop_speed,
        "latched_states": latched_states,
    }
    rows = [
        prevention_row(
            cfg, ads, detector, unguarded, guarded, nominal_guarded, predicted, recover_after,
            **common,
        )
    ]  # fmt: skip
    for label in dict.fromkeys(labels):
        mine = [i for i, lab in enumerate(labels) if lab == label]
        rows.append(
            prevention_row(
                cfg, ads, detector, [unguarded[i] for i in mine], [guarded[i] for i in mine],
                nominal_guarded, [predicted[i] for i in mine], recover_after,
                anomaly=label, **common,
            )
        )  # fmt: skip
    return rows
