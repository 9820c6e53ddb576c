"""The evaluation campaign: validated campaign files, resumable cells, prevention accounting,
the no-edit-without-cause check on hand-made logs, and results.json as a typed model."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from deepguard.specs import SpecError
from deepguard.testbed.cells import CellStore, check_artifacts
from deepguard.testbed.config import CampaignConfig, load_campaign, quick_demo_config
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.results import CampaignResults, PredictionRow, campaign_meta
from deepguard.testbed.tables import (
    PreventionCriteria,
    PreventionRuns,
    edits_without_cause,
    prevention_row,
)


def log(
    n: int,
    *,
    misbehaviour=(),
    level=None,
    mode=None,
    state=None,
    band=None,
    intervened=None,
    speed: float = 10.0,
) -> dict[str, np.ndarray]:
    flags = np.zeros(n, int)
    flags[list(misbehaviour)] = 1
    return {
        "misbehaviour": flags,
        "level": np.asarray(level if level is not None else [0] * n),
        "mode": np.asarray(mode if mode is not None else ["auto"] * n),
        "state": np.asarray(state if state is not None else ["NOMINAL"] * n),
        "band": np.asarray(band if band is not None else ["N"] * n),
        "intervened": np.asarray(intervened if intervened is not None else [0] * n),
        "speed": np.full(n, speed),
        "cte": np.zeros(n),
        "handover": np.zeros(n, int),
        "warning": np.zeros(n, int),
        "edited_brake": np.zeros(n),
    }


#: What every Table 5 row of these tests is computed with (no near miss, no stop at speed 10).
GUARD = PreventionCriteria(
    "deepguard-calibrated", recover_after=25, near_miss_cte=2.0, stop_speed=0.5
)


def test_campaign_yaml_errors_name_field_and_line(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("name: x\nads: [dave2, tesla]\n")
    with pytest.raises(SpecError) as info:
        load_campaign(path)
    assert info.value.field == "ads.1" and info.value.line == 2


def test_test_tracks_must_be_unseen() -> None:
    with pytest.raises(ValueError, match="unseen"):
        CampaignConfig(train_tracks=(1, 2), test_tracks=(2, 1000))


def test_shipped_campaign_files_are_valid() -> None:
    root = Path(__file__).resolve().parents[2] / "examples" / "campaigns"
    from deepguard.testbed.highway.cli import campaign_environment
    from deepguard.testbed.highway.config import load_highway_campaign

    for path in root.glob("*.yaml"):
        if campaign_environment(path) == "highway":  # the highway testbed's own model
            assert load_highway_campaign(path).name
            continue
        cfg = load_campaign(path)
        assert not set(cfg.train_tracks) & set(cfg.test_tracks)


def test_quick_demo_is_small() -> None:
    cfg = quick_demo_config()
    assert len(cfg.runs) * cfg.steps <= 1000


def test_cells_survive_a_restart(tmp_path: Path) -> None:
    store = CellStore(tmp_path)
    store.mark("unguarded/dave2/fog@1/track1000", {"misbehaviours": [120]})
    again = CellStore(tmp_path)  # a new process after a kill
    assert again.done("unguarded/dave2/fog@1/track1000")
    assert again.summary("unguarded/dave2/fog@1/track1000") == {"misbehaviours": [120]}
    assert not again.done("unguarded/dave2/fog@1/track1001")
    assert not list(tmp_path.rglob("*.tmp"))  # markers are written atomically


def test_prevention_accounting_on_hand_made_runs() -> None:
    cfg = CampaignConfig()
    n = 400
    # run A: unguarded crash at 300; guarded run stops and hands over -> prevented by hand-over
    # run B: unguarded crash at 200; guarded run still crashes at 210 -> not prevented
    # run C: unguarded survives; guarded slowed it (level 2) -> needless edit
    unguarded = [log(n, misbehaviour=[300]), log(n, misbehaviour=[200]), log(n)]
    modes_a = ["auto"] * 250 + ["disengaged"] * 50 + ["manual"] * 100
    guarded = [
        log(n, mode=modes_a, level=[0] * 250 + [3] * 150),
        log(n, misbehaviour=[210]),
        log(n, level=[0] * 100 + [2] * 50 + [0] * 250),
    ]
    nominal = [
        log(
            n,
            intervened=[0] * 100 + [1] * 10 + [0] * 290,
            band=["N"] * 99 + ["B1"] * 11 + ["N"] * 290,
            state=["NOMINAL"] * 100 + ["L1.r0"] * 10 + ["NOMINAL"] * 290,
        )
    ]
    runs = PreventionRuns(
        unguarded, guarded, predicted=[True, True, False], nominal_guarded=nominal
    )
    row = prevention_row(cfg, "dave2", "vae", runs, GUARD)
    assert row.misbehaviours == 2
    assert row.predicted_pct == 100.0
    assert row.prevented_pct == 50.0
    assert row.prevented_by_handover_pct == 50.0 and row.prevented_on_road_pct == 0.0
    assert row.not_prevented_pct == 50.0
    assert row.needless_edit_pct == 100.0
    km = n * 10.0 / 50 / 1000
    assert row.nominal_interventions_per_km == pytest.approx(1 / km)
    assert row.edits_without_cause == 0


def test_rates_without_cases_are_null_not_nan() -> None:
    """No misbehaviour to predict and no nominal run: the rates are undefined (null in JSON)."""
    quiet = [log(50)]
    runs = PreventionRuns(quiet, quiet, [False])
    row = prevention_row(CampaignConfig(), "dave2", "vae", runs, GUARD)
    assert row.misbehaviours == 0 and row.predicted_pct is None
    assert row.nominal_interventions_per_km is None and row.needless_edit_pct == 0.0
    assert json.loads(row.model_dump_json())["prevented_pct"] is None


def test_edit_without_a_non_nominal_verdict_is_flagged() -> None:
    ok = log(
        10,
        band=["N", "B2"] + ["N"] * 8,
        state=["NOMINAL"] + ["L2.r0"] * 9,
        intervened=[0] + [1] * 9,
    )
    assert edits_without_cause(ok, recover_after=25) == 0
    stale = log(40, band=["B2"] + ["N"] * 39, state=["L2.r0"] * 40, intervened=[1] * 40)
    assert edits_without_cause(stale, recover_after=25) == 40 - 26
    uncaused = log(5, band=["N"] * 5, state=["NOMINAL"] * 5, intervened=[0, 0, 1, 0, 0])
    assert edits_without_cause(uncaused, recover_after=25) == 1


def test_resuming_an_output_folder_with_retrained_artifacts_is_refused(tmp_path: Path) -> None:
    """Cells (recorded errors, guarded runs) are only reused with the artifacts that made them."""
    check_artifacts(tmp_path, {"ads dave2": "aaaa", "monitor dave2/vae": "bbbb"})
    check_artifacts(tmp_path, {"ads dave2": "aaaa"})  # same artifacts: fine
    check_artifacts(tmp_path, {"monitor dave2/dae": "cccc"})  # a new detector: recorded
    with pytest.raises(TestbedError, match="monitor dave2/vae"):
        check_artifacts(tmp_path, {"monitor dave2/vae": "dddd"})


def test_campaign_files_name_unknown_detectors_and_effects(tmp_path: Path) -> None:
    """A typo in a campaign is refused when it is read, not after hours of training."""
    path = tmp_path / "c.yaml"
    path.write_text("detectors: [vae, vea]\n")
    with pytest.raises(SpecError) as info:
        load_campaign(path)
    assert info.value.field == "detectors.1" and "unknown detector" in str(info.value)
    path.write_text("anomalies:\n  - kind: fog\n  - kind: smog\n")
    with pytest.raises(SpecError) as info:
        load_campaign(path)
    assert info.value.field == "anomalies.1.kind" and info.value.line == 3


def _results(**table4: float) -> CampaignResults:
    values = {"auc_prc": 1.0, "tpr": 1.0, "fpr": 0.0, "f1": 1.0, "precision": 1.0, **table4}
    row = PredictionRow(
        approach="DeepGuard", ads="dave2", detector="vae", threshold=0.01,
        tp=1, fp=0, tn=2, fn=0, auc_prc_frames=0.5, **values,
    )  # fmt: skip
    return CampaignResults(
        table4=(row,), table5=(), ttm=(), score_by_outcome=(),
        meta=campaign_meta(quick_demo_config(), 1.0),
    )  # fmt: skip


finite_or_not = st.floats(allow_nan=True, allow_infinity=True)


@given(auc=finite_or_not, tpr=finite_or_not)
def test_results_json_round_trips_with_undefined_rates_as_null(auc: float, tpr: float) -> None:
    results = _results(auc_prc=auc, tpr=tpr)
    text = results.model_dump_json()
    row = json.loads(text)["table4"][0]
    assert row["auc_prc"] == (auc if math.isfinite(auc) else None)
    assert row["tpr"] == (tpr if math.isfinite(tpr) else None)
    assert CampaignResults.model_validate_json(text) == results


def test_results_file_is_validated_by_the_model(tmp_path: Path) -> None:
    """The schema is the model: a results.json lacking a column or with an extra one fails."""
    path = _results().write(tmp_path / "results.json")
    assert CampaignResults.read(path) == _results()
    data = json.loads(path.read_text())
    assert list(data) == [
        "table4", "table5", "ttm", "score_by_outcome", "meta", "survival", "survivors",
        "frontier",
    ]  # fmt: skip
    del data["table4"][0]["auc_prc"]
    with pytest.raises(ValidationError, match="table4.0.auc_prc"):
        CampaignResults.model_validate(data)
    data = json.loads(path.read_text())
    data["meta"]["colour"] = "red"
    with pytest.raises(ValidationError, match="meta.colour"):
        CampaignResults.model_validate(data)


def test_the_full_campaign_results_file_loads() -> None:
    """The results.json shipped with the full campaign is a valid CampaignResults."""
    path = Path(__file__).resolve().parents[2] / "examples/results/full-campaign/results.json"
    results = CampaignResults.read(path)
    assert results.table4 and results.table5 and results.meta.campaign
