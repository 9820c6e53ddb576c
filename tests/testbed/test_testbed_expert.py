"""The expert keeps to the centreline; noise and the delayed human behave."""

from __future__ import annotations

import numpy as np

from deepguard.testbed.expert import DelayedHuman, Expert, SteeringNoise
from deepguard.testbed.sim import CarRacingSim


def test_expert_keeps_lane_at_speed() -> None:
    sim = CarRacingSim(seed=1003)
    sim.reset()
    expert = Expert()
    worst, speeds = 0.0, []
    for i in range(300):
        sim.step(expert.act(sim))
        st = sim.state()
        if i > 50:
            worst = max(worst, abs(st.cte))
            speeds.append(st.speed)
            assert st.wheels_on_road == 4
    assert worst < 2.0
    assert np.mean(speeds) > 10.0


def test_delayed_human_lags_the_expert() -> None:
    sim = CarRacingSim(seed=5)
    sim.reset()
    human = DelayedHuman(delay=3)
    out = [human.act(sim) for _ in range(3)]
    assert all(np.array_equal(o, np.zeros(3)) for o in out)
    assert human.act(sim)[1] > 0  # the expert's first command: accelerate


def test_noise_is_seeded_and_switches() -> None:
    a = [SteeringNoise(seed=3).sample() for _ in range(1)]
    n1, n2 = SteeringNoise(seed=3), SteeringNoise(seed=3)
    s1 = [n1.sample() for _ in range(300)]
    s2 = [n2.sample() for _ in range(300)]
    assert s1 == s2 and a[0] == s1[0]
    assert any(v == 0.0 for v in s1) and any(v != 0.0 for v in s1)
