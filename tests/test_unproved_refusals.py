"""Nothing unproved runs, and what runs is what was proved (issue 19 §2).

A guard whose spec ``deepguard check`` rejects is refused by every entry point that runs one —
``GuardedEnv``, the testbed's one guard builder (``drive --guarded``, ``serve udacity``,
campaigns and the demo) — naming the first violated property, unless the user says
``allow_unproved=True`` / ``--unproved``: then it is printed, noted in the audit log and listed
in the campaign's results. The enforcer refuses bands that do not fit the spec's signal, and
the C backend reads every verdict the Python runtime reads the same way.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import pytest

from deepguard.enforcer import Enforcer, EnforcerError, compile_spec
from deepguard.proofs import ProofError, prove
from deepguard.specs import (
    DeepGuardWarning,
    ResolvedBands,
    Verdict,
    load_spec,
    shipped_spec_path,
)

ROOT = Path(__file__).resolve().parents[1]
BROKEN = ROOT / "examples" / "specs" / "broken-never-hands-over.yaml"


def test_prove_stamps_a_proved_automaton_and_refuses_a_broken_one() -> None:
    proved = prove(compile_spec(load_spec(shipped_spec_path())))
    assert proved.proof_status() == (True, "")
    with pytest.raises(ProofError, match="safe_disengagement is violated"):
        prove(compile_spec(load_spec(BROKEN)))
    allowed = prove(compile_spec(load_spec(BROKEN)), allow_unproved=True)
    ok, why = allowed.proof_status()
    assert not ok and why.startswith("violates safe_disengagement")


def test_a_stamp_proves_only_the_automaton_it_was_made_for() -> None:
    proved = prove(compile_spec(load_spec(shipped_spec_path())))
    src, sym, _dst, edit, why = proved.edges[0]
    mutant = proved.replace_edges(((src, sym, "L3", edit, why), *proved.edges[1:]))
    assert mutant.proof_status()[0] is False
    from dataclasses import replace

    forged = replace(mutant, proof=proved.proof)  # the original's stamp copied onto a mutant
    assert forged.proof_status() == (False, "its proof is about another automaton")


class _Quiet:
    def reset(self) -> None:
        pass

    def step(self, frame: object) -> Verdict:
        return Verdict(zone=0, score=0.0, error=0.0)


def _env():  # noqa: ANN202 - a tiny gymnasium env (no box2d needed)
    gym = pytest.importorskip("gymnasium")
    import numpy as np

    class Still(gym.Env):
        observation_space = gym.spaces.Box(0, 1, (2,))
        action_space = gym.spaces.Box(-1, 1, (3,))

        def reset(self, *, seed=None, options=None):  # noqa: ANN001, ANN202
            super().reset(seed=seed)
            return np.zeros(2, dtype=np.float32), {}

        def step(self, action):  # noqa: ANN001, ANN202
            return np.zeros(2, dtype=np.float32), 0.0, False, False, {}

    return Still()


def test_guarded_env_refuses_an_unproved_guard_naming_why() -> None:
    from deepguard.enforcer.gym import GuardedEnv

    never_checked = Enforcer(compile_spec(load_spec(shipped_spec_path())))
    with pytest.raises(EnforcerError, match="never checked"):
        GuardedEnv(_env(), _Quiet(), never_checked, lambda env: 5.0)
    broken = Enforcer(prove(compile_spec(load_spec(BROKEN)), allow_unproved=True))
    with pytest.raises(EnforcerError, match="violates safe_disengagement"):
        GuardedEnv(_env(), _Quiet(), broken, lambda env: 5.0)
    proved = Enforcer(prove(compile_spec(load_spec(shipped_spec_path()))))
    GuardedEnv(_env(), _Quiet(), proved, lambda env: 5.0)  # runs


def test_guarded_env_refuses_a_guard_proved_for_another_frame_rate() -> None:
    """The dwell times were proved in steps of 1 / timing.fps seconds (dwell_floor): a spec
    that declares 2 fps would release its brake 25x sooner in a 50 fps environment."""
    from deepguard.enforcer.gym import GuardedEnv
    from deepguard.specs import spec_from_data

    fast_env = _env()
    fast_env.metadata = {"render_fps": 50}
    paper = Enforcer(prove(compile_spec(load_spec(shipped_spec_path()))))  # fps 50
    GuardedEnv(fast_env, _Quiet(), paper, lambda env: 5.0)  # the rate it was proved for
    document = load_spec(shipped_spec_path()).model_dump(by_alias=True)
    document["timing"]["fps"] = 2.0
    slow = Enforcer(prove(compile_spec(spec_from_data(document))))
    with pytest.raises(EnforcerError, match="declares timing.fps 2 but the environment runs at 50"):
        GuardedEnv(fast_env, _Quiet(), slow, lambda env: 5.0)
    GuardedEnv(_env(), _Quiet(), slow, lambda env: 5.0)  # an env that declares no rate


def test_guarded_env_runs_an_unproved_guard_only_when_told_and_says_so() -> None:
    from deepguard.enforcer.gym import GuardedEnv

    broken = Enforcer(prove(compile_spec(load_spec(BROKEN)), allow_unproved=True))
    with pytest.warns(DeepGuardWarning, match="not proved|proved guards only"):
        env = GuardedEnv(_env(), _Quiet(), broken, lambda env: 5.0, allow_unproved=True)
    (note,) = env.enforcer.audit.notes
    assert note["kind"] == "unproved" and "safe_disengagement" in note["why"]


def test_the_testbed_refuses_a_guard_that_does_not_prove() -> None:
    from deepguard.testbed.guards import load_guard, load_guards

    with pytest.raises(ProofError, match="safe_disengagement"):
        load_guard(str(BROKEN))
    with pytest.raises(ProofError, match="safe_disengagement"):
        load_guards(["deepguard", str(BROKEN)])
    plan = load_guard(str(BROKEN), allow_unproved=True)
    assert plan.unproved.startswith("violates safe_disengagement")
    assert load_guard("deepguard").unproved == ""


def test_an_unproved_guard_built_by_choice_is_noted_in_its_audit_log() -> None:
    from deepguard.testbed.guard_builder import GuardMonitors, build_guard
    from deepguard.testbed.guards import load_guard

    class Camera:  # a stand-in camera monitor banded by the plan's own cuts
        def __init__(self, plan: object) -> None:
            self.bands = plan.spec.signals["novelty"].resolve()  # type: ignore[attr-defined]

    plan = load_guard(str(BROKEN), allow_unproved=True)
    guard = build_guard(plan, GuardMonitors(Camera(plan), rebanded=False))
    (note,) = guard.enforcer.audit.notes
    assert note == {**note, "kind": "unproved", "spec": plan.name}
    paper = load_guard("deepguard")
    proved = build_guard(paper, GuardMonitors(Camera(paper), rebanded=False))
    assert proved.enforcer.audit.notes == []


def test_campaign_results_list_the_guards_run_unproved() -> None:
    from deepguard.testbed.config import CampaignConfig
    from deepguard.testbed.results import campaign_meta

    meta = campaign_meta(CampaignConfig(name="x", allow_unproved=True), 1.0, None, {"g": "why"})
    assert meta.unproved_guards == {"g": "why"}
    assert campaign_meta(CampaignConfig(name="x"), 1.0).unproved_guards == {}


def test_the_campaign_commands_refuse_an_unproved_guard_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from deepguard.cli import main

    cache = tmp_path / "cache"
    argv = ["demo", "--quick", "--cache", str(cache), "--out", str(tmp_path / "o")]
    assert main([*argv, "--guard", str(BROKEN)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "safe_disengagement" in err and "--unproved" in err
    assert not cache.exists() or not any(cache.iterdir())  # refused before training


def test_serve_udacity_refuses_an_unproved_spec(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("socketio")
    from deepguard.cli import main

    argv = ["serve", "udacity", "--spec", str(BROKEN), "--ads", "x", "--monitor", "y"]
    assert main([*argv, "--log", str(tmp_path / "r.csv"), "--port", "0", "--duration", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "safe_disengagement" in err


def test_bands_that_do_not_fit_the_spec_are_refused() -> None:
    automaton = compile_spec(load_spec(shipped_spec_path()))  # novelty: N B1 B1+ B2 B3
    five_cuts = ResolvedBands(cuts=(0.1, 0.2, 0.3), zones=("N", "B1", "B2", "B3"))
    with pytest.raises(EnforcerError, match="do not match the zones"):
        Enforcer(automaton, bands=five_cuts)
    with pytest.raises(EnforcerError, match="unknown signal"):
        Enforcer(automaton, bands={"cte": automaton.spec.signals["novelty"].resolve()})
    two = compile_spec(load_spec(ROOT / "examples" / "specs" / "v2-two-signals.yaml"))
    with pytest.raises(EnforcerError, match="one set of bands given for 2 signals"):
        Enforcer(two, bands=automaton.spec.signals["novelty"].resolve())


def test_the_c_backend_reads_a_verdict_as_python_does() -> None:
    from deepguard.enforcer.cbackend import CEnforcer, c_compiler

    if c_compiler() is None:
        pytest.skip("no C compiler")
    automaton = compile_spec(load_spec(shipped_spec_path()))
    for verdict in (
        Verdict(zone=4, score=0.1, error=0.1),
        Verdict(zone=9, score=0.0, error=0.0),
        Verdict.faulted("camera"),
        "B1+",
        math.nan,
    ):
        py, c = Enforcer(automaton), CEnforcer(automaton)
        with warnings.catch_warnings():
            want, got = (
                py.step(verdict, (0.0, 0.7, 0.0), 8.0),
                c.step(verdict, (0.0, 0.7, 0.0), 8.0),
            )
        assert got._replace(reason="") == want._replace(reason=""), verdict
    d = CEnforcer(automaton).step(Verdict(zone=4, score=0.1, error=0.1), (0.0, 0.7, 0.0), 8.0)
    assert (d.state, d.band, d.fault) == ("L3", "novelty=B3", False)
