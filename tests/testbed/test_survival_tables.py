"""Survival-aware prediction, the survivor rule and Table 5's survival columns on hand-made
runs (no simulator): survivors of an anomaly count against a guard that alarms or stops in them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from deepguard.testbed.config import AnomalySetting, CampaignConfig, quick_demo_config
from deepguard.testbed.metrics import WindowProtocol
from deepguard.testbed.report import write_report
from deepguard.testbed.results import (
    PAPER_APPROACHES,
    CampaignResults,
    PredictionRow,
    PreventionRow,
    SurvivalRow,
    campaign_meta,
)
from deepguard.testbed.runs import RecordedRun
from deepguard.testbed.tables import (
    PreventionCriteria,
    PreventionRuns,
    ScoredRuns,
    guard_stops,
    prediction_rows,
    prevention_row,
    prevention_rows_per_anomaly,
    survival_rows,
    survivor_rows,
)

FOG, RAIN = AnomalySetting(kind="fog"), AnomalySetting(kind="rain")
#: 10 fps: anomaly window 10 frames ending 5 before the misbehaviour; normal windows 10 frames.
PROTOCOL = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1.0, normal_seconds=1.0)
N = 40
CRASH = 30
GUARD = PreventionCriteria("deepguard-aware", recover_after=25, near_miss_cte=2.0, stop_speed=0.5)


def crash_flags(crashes: bool) -> np.ndarray:
    flags = np.zeros(N, bool)
    if crashes:
        flags[CRASH] = True
    return flags


def campaign(failing: float, survivor: float, nominal: float = 0.0) -> ScoredRuns:
    """Two fog runs that fail, one fog run the ADS survives, one nominal run; each run's
    score is constant at the level given for its kind."""
    runs = [
        RecordedRun(FOG, 1, "fail1"),
        RecordedRun(FOG, 2, "fail2"),
        RecordedRun(FOG, 3, "copes"),
        RecordedRun(None, 1, "nominal"),
    ]
    level = {"fail1": failing, "fail2": failing, "copes": survivor, "nominal": nominal}
    scores = {k: np.full(N, v) for k, v in level.items()}
    flags = {k: crash_flags(k.startswith("fail")) for k in level}
    return ScoredRuns(runs, scores, flags)


def test_an_alarm_in_a_survivor_is_a_false_alarm_only_when_survival_counts() -> None:
    scored = campaign(failing=0.9, survivor=0.9)
    table4, _ = prediction_rows("DeepGuard", "dave2", "vae", scored, 0.5, PROTOCOL)
    row = survival_rows("DeepGuard", "dave2", "vae", scored, 0.5, PROTOCOL)[0]
    assert table4.fp == 0 and table4.precision == 1.0  # Table 4 ignores the survivor
    assert row.anomaly == "all" and row.fp == 1 and row.precision == pytest.approx(2 / 3)
    assert (row.failing_runs, row.survivor_runs, row.nominal_runs) == (2, 1, 1)
    assert row.tn == 4  # the nominal run's four quiet windows; the survivor's are all alarmed


@given(
    failing=st.floats(0.05, 1.0),
    survivor=st.floats(0.05, 1.0),
)
@settings(max_examples=30, deadline=None)
def test_a_score_that_ranks_failures_above_survivors_wins(failing: float, survivor: float) -> None:
    if abs(failing - survivor) < 1e-3:
        return
    ranks_right = survival_rows("cte", "dave2", "", campaign(failing, survivor), 0.5, PROTOCOL)[0]
    ranks_wrong = survival_rows("cte", "dave2", "", campaign(survivor, failing), 0.5, PROTOCOL)[0]
    high, low = (ranks_right, ranks_wrong) if failing > survivor else (ranks_wrong, ranks_right)
    assert high.auc_prc == pytest.approx(1.0)
    assert low.auc_prc is not None and low.auc_prc < high.auc_prc - 0.1


@given(
    kinds=st.lists(st.sampled_from(["fog", "rain", "nominal"]), min_size=1, max_size=8),
    fails=st.lists(st.booleans(), min_size=8, max_size=8),
)
@settings(max_examples=30, deadline=None)
def test_per_anomaly_survival_rows_partition_the_anomalous_runs(kinds, fails) -> None:
    settings_of = {"fog": FOG, "rain": RAIN, "nominal": None}
    runs = [RecordedRun(settings_of[k], i, f"r{i}") for i, k in enumerate(kinds)]
    flags = {r.key: crash_flags(bool(r.setting) and fails[i]) for i, r in enumerate(runs)}
    scores = {r.key: np.linspace(0, 1, N) for r in runs}
    rows = survival_rows(
        "DeepGuard", "dave2", "vae", ScoredRuns(runs, scores, flags), 0.5, PROTOCOL
    )
    everything, parts = rows[0], rows[1:]
    assert everything.anomaly == "all"
    assert [p.anomaly for p in parts] == list(dict.fromkeys(r.setting.label for r in runs
                                                            if r.setting))  # fmt: skip
    for column in ("failing_runs", "survivor_runs", "tp", "fn"):
        assert sum(getattr(p, column) for p in parts) == getattr(everything, column)
    assert all(p.nominal_runs == everything.nominal_runs == kinds.count("nominal") for p in parts)


def test_a_survivor_is_stable_when_its_exposure_outlasts_late_failures_twice() -> None:
    runs = [RecordedRun(FOG, t, f"fog{t}") for t in (1, 2, 3)] + [
        RecordedRun(RAIN, t, f"rain{t}") for t in (1, 2)
    ]
    flags = {r.key: np.zeros(600, bool) for r in runs}
    flags["fog1"][150] = True  # during the ramp: says nothing about full intensity
    flags["fog2"][450] = True  # 50 steps after full intensity (step 400)
    flags["rain1"][520] = True  # 120 steps after: the 200-step exposure is too short
    fog, rain = survivor_rows("dave2", runs, flags, ramp_start=100, ramp_steps=300, steps=600)
    assert (fog.anomaly, fog.runs, fog.survived, fog.exposure_steps) == ("fog@1", 3, 1, 200)
    assert (fog.onsets_after_full, fog.latest_onset_after_full, fog.stable) == (1, 50, True)
    assert (rain.survived, rain.latest_onset_after_full, rain.stable) == (1, 120, False)


def log(
    n: int = 400,
    *,
    misbehaviour=(),
    speed=10.0,
    mode=None,
    handover=(),
    cte: float = 0.5,
    warning=None,
    level=None,
) -> dict[str, np.ndarray]:
    flags = np.zeros(n, int)
    flags[list(misbehaviour)] = 1
    hand = np.zeros(n, int)
    hand[list(handover)] = 1
    return {
        "misbehaviour": flags,
        "level": np.asarray(level if level is not None else [0] * n),
        "mode": np.asarray(mode if mode is not None else ["auto"] * n),
        "state": np.asarray(["NOMINAL"] * n),
        "band": np.asarray(["N"] * n),
        "intervened": np.zeros(n, int),
        "speed": np.broadcast_to(np.asarray(speed, float), (n,)).copy(),
        "cte": np.full(n, cte),
        "handover": hand,
        "warning": np.asarray(warning if warning is not None else [0] * n),
        "edited_brake": np.zeros(n),
    }


def table5(unguarded, guarded, nominal=(), predicted=None) -> PreventionRow:
    predicted = [True] * len(unguarded) if predicted is None else predicted
    runs = PreventionRuns(unguarded, guarded, predicted, list(nominal))
    return prevention_row(CampaignConfig(), "dave2", "vae", runs, GUARD)


def test_a_handover_is_a_needless_stop_in_a_survivor_not_in_a_failing_run() -> None:
    survivor, failing = log(), log(misbehaviour=[300])
    stopped = log(handover=[250])
    row = table5([survivor, failing], [log(), stopped])
    assert row.survivors == 1 and row.needless_stop_pct == 0.0 and row.prevented_pct == 100.0
    row = table5([survivor, failing], [stopped, stopped])
    assert row.needless_stop_pct == 100.0 and row.needless_stop_clear_pct == 100.0
    assert row.needless_edit_pct == 0.0  # a stop is not an edit of level >= 2 (kept as before)


def test_near_miss_survivors_are_left_out_of_the_clear_needless_stops() -> None:
    near, clear = log(cte=2.5), log(cte=1.0)
    row = table5([near, clear], [log(handover=[100]), log()])
    assert row.survivors == 2 and row.near_miss_survivors == 1
    assert row.needless_stop_pct == 50.0 and row.needless_stop_clear_pct == 0.0


def test_braking_to_rest_is_a_guard_stop_but_braking_at_speed_is_not() -> None:
    g = log(4, speed=[12.0, 6.0, 0.3, 0.0])
    g["intervened"] = np.array([0, 1, 1, 0])
    g["edited_brake"] = np.array([0.0, 0.8, 0.8, 0.0])
    assert guard_stops(g, stop_speed=0.5).tolist() == [False, False, True, False]
    g["mode"] = np.array(["auto", "auto", "auto", "disengaged"])
    assert guard_stops(g, stop_speed=0.5).tolist() == [False, False, True, True]


def test_autonomous_distance_share_counts_only_the_ads_driving() -> None:
    unguarded = log(speed=10.0)
    assert table5([unguarded], [log(speed=10.0)]).autonomous_distance_share == 1.0
    halted = log(speed=[10.0] * 200 + [0.0] * 200)
    assert table5([unguarded], [halted]).autonomous_distance_share == pytest.approx(0.5)
    human = log(speed=10.0, mode=["auto"] * 100 + ["manual"] * 300)
    assert table5([unguarded], [human]).autonomous_distance_share == pytest.approx(0.25)
    failing_only = table5([log(misbehaviour=[100])], [halted])
    assert failing_only.survivors == 0 and failing_only.autonomous_distance_share is None


@given(
    slowdown=st.lists(st.floats(0.0, 1.0), min_size=50, max_size=50),
    modes=st.lists(st.sampled_from(["auto", "manual", "disengaged"]), min_size=50, max_size=50),
    speed=st.floats(0.1, 30.0),
)
@settings(max_examples=50, deadline=None)
def test_autonomous_distance_share_of_a_never_faster_guard_is_a_share(slowdown, modes, speed):
    unguarded = log(50, speed=speed)
    guarded = log(50, speed=speed * np.asarray(slowdown), mode=modes)
    share = table5([unguarded], [guarded]).autonomous_distance_share
    assert share is not None and 0.0 <= share <= 1.0


def test_prevented_of_all_counts_misbehaviours_the_score_did_not_predict() -> None:
    row = table5([log(misbehaviour=[300]), log(misbehaviour=[200])], [log(), log()],
                 predicted=[True, False])  # fmt: skip
    assert row.misbehaviours == 2 and row.predicted_pct == 50.0
    assert row.prevented_pct == 100.0 and row.prevented_of_all_pct == 100.0
    row = table5([log(misbehaviour=[300])], [log(misbehaviour=[305])])
    assert row.prevented_pct == 0.0 and row.prevented_of_all_pct == 0.0


def test_nominal_warnings_and_edits_are_episodes_per_km() -> None:
    nominal = log(warning=[0] * 100 + [1] * 20 + [0] * 100 + [1] * 30 + [0] * 150)
    nominal["intervened"] = np.array([0] * 100 + [1] * 5 + [0] * 295)
    row = table5([log()], [log()], nominal=[nominal])
    km = 400 * 10.0 / 50 / 1000  # CampaignConfig's 50 fps
    assert row.nominal_km == pytest.approx(km)
    assert row.nominal_warnings_per_km == pytest.approx(2 / km)
    assert row.nominal_edits_per_km == row.nominal_interventions_per_km == pytest.approx(1 / km)


def test_per_anomaly_prevention_rows_partition_the_runs() -> None:
    unguarded = [log(misbehaviour=[300]), log(), log(misbehaviour=[100]), log()]
    guarded = [log(), log(handover=[50]), log(misbehaviour=[100]), log()]
    runs = PreventionRuns(unguarded, guarded, [True] * 4)
    labels = ["fog@1", "fog@1", "rain@1", "rain@1"]
    rows = prevention_rows_per_anomaly(CampaignConfig(), "dave2", "vae", runs, GUARD, labels=labels)
    everything, fog, rain = rows
    assert [r.anomaly for r in rows] == ["all", "fog@1", "rain@1"]
    assert all(r.spec == "deepguard-aware" for r in rows)
    assert (fog.misbehaviours, fog.survivors, fog.needless_stop_pct) == (1, 1, 100.0)
    assert (rain.misbehaviours, rain.survivors, rain.needless_stop_pct) == (1, 1, 0.0)
    assert everything.misbehaviours == 2 and everything.survivors == 2
    assert everything.prevented_of_all_pct == 50.0 and everything.needless_stop_pct == 50.0
    with pytest.raises(ValueError, match="pair up"):
        prevention_rows_per_anomaly(CampaignConfig(), "dave2", "vae", runs, GUARD, labels=["fog@1"])


def test_approaches_are_open_labels_but_not_free_text() -> None:
    scored = campaign(failing=0.9, survivor=0.2)
    row = survival_rows("cte", "dave2", "", scored, 0.5, PROTOCOL)[0]
    for label in (*PAPER_APPROACHES, "mc_dropout", "guard:deepguard-aware", "guard:my.v2+x"):
        assert row.model_copy(update={"approach": label}).approach == label
        table4, _ = prediction_rows(label, "dave2", "vae", scored, 0.5, PROTOCOL)
        assert isinstance(table4, PredictionRow) and table4.approach == label
    for bad in ("", "guard: two words", "cte;drop"):
        with pytest.raises(ValidationError, match="approach"):
            SurvivalRow.model_validate({**row.model_dump(), "approach": bad})


def results_with_survival() -> CampaignResults:
    scored = campaign(failing=0.9, survivor=0.2)
    survival = survival_rows("guard:deepguard-aware", "dave2", "", scored, 0.5, PROTOCOL)
    survivors = survivor_rows(
        "dave2", scored.runs, scored.flags, ramp_start=5, ramp_steps=10, steps=N
    )
    prevention = table5([log(misbehaviour=[300]), log()], [log(), log(handover=[10])], [log()])
    return CampaignResults(
        table4=(), table5=(prevention,), ttm=(), score_by_outcome=(),
        meta=campaign_meta(quick_demo_config(), 1.0, near_miss_cte=2.0),
        survival=tuple(survival), survivors=tuple(survivors),
    )  # fmt: skip


def test_results_with_survival_rows_round_trip_and_old_files_load(tmp_path: Path) -> None:
    results = results_with_survival()
    path = results.write(tmp_path / "results.json")
    assert CampaignResults.read(path) == results
    old = json.loads(path.read_text())
    del old["survival"], old["survivors"], old["meta"]["near_miss_cte"]
    new_columns = {
        "spec", "anomaly", "prevented_of_all_pct", "survivors", "near_miss_survivors",
        "needless_stop_pct", "needless_stop_clear_pct", "nominal_warnings_per_km",
        "nominal_edits_per_km", "autonomous_distance_share",
    }  # fmt: skip
    assert new_columns <= set(PreventionRow.model_fields)
    old["table5"] = [{k: v for k, v in r.items() if k not in new_columns} for r in old["table5"]]
    loaded = CampaignResults.model_validate(old)
    assert loaded.survival == () and loaded.survivors == ()
    row = loaded.table5[0]
    assert row.spec == "" and row.anomaly == "all" and row.needless_stop_pct is None
    assert row.nominal_edits_per_km == results.table5[0].nominal_interventions_per_km


def test_the_report_shows_the_survival_tables_only_when_there_are_rows(tmp_path: Path) -> None:
    results = results_with_survival()
    text = write_report(results, {}, tmp_path).read_text()
    for heading in ("## Survival-aware prediction", "### Survivors of finite runs"):
        assert heading in text
    assert "guard:deepguard-aware" in text and "reaches 2 m" in text
    assert "| deepguard-aware | dave2 | vae |" in text  # Table 5 names the guard spec
    bare = results.model_copy(update={"survival": (), "survivors": (), "table5": ()})
    text = write_report(bare, {}, tmp_path).read_text()
    assert "Survival-aware" not in text and "Survivors of finite runs" not in text
    assert "## Table 5" in text


def test_an_edit_under_an_all_nominal_v2_verdict_is_an_edit_without_cause():
    from deepguard.testbed.prevention import edits_without_cause

    def log(band: str) -> dict[str, np.ndarray]:
        return {
            "state": np.array(["NOMINAL", "ease.r0", "ease.r0"]),
            "band": np.array([band] * 3),
            "intervened": np.array([0, 1, 1]),
            "mode": np.array(["auto"] * 3),
        }

    assert edits_without_cause(log("novelty=N cte=N"), recover_after=25) == 2
    assert edits_without_cause(log("novelty=B2 cte=N"), recover_after=25) == 0
    latched = {**log("novelty=N cte=N"), "state": np.array(["stop"] * 3)}
    latched["band"] = np.array(["novelty=N cte=B2", "novelty=N cte=N", "novelty=N cte=N"])
    assert edits_without_cause(latched, 25, latched_states=("stop", "DISENGAGED")) == 0


def test_first_onset_figures_take_one_positive_per_failing_run():
    from deepguard.testbed.config import AnomalySetting
    from deepguard.testbed.metrics import WindowProtocol
    from deepguard.testbed.runs import RecordedRun
    from deepguard.testbed.tables import ScoredRuns, survival_rows

    fog = AnomalySetting(kind="fog")
    runs = [RecordedRun(fog, 1, "fails"), RecordedRun(None, 1, "nominal")]
    flags = np.zeros(100, bool)
    flags[[30, 60, 90]] = True  # three misbehaviours, restarted after each
    scores = np.zeros(100)
    scores[40:90] = 1.0  # only the repeats after the first one are announced
    p = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1, normal_seconds=1)
    scored = ScoredRuns(
        runs,
        {"fails": scores, "nominal": np.zeros(100)},
        {"fails": flags, "nominal": np.zeros(100, bool)},
    )
    row = survival_rows("x", "dave2", "", scored, 0.5, p)[0]
    assert row.tpr == pytest.approx(2 / 3)
    assert row.first_onset_tpr == 0.0
