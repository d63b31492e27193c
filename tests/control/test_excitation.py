"""The exciting trajectory for identification: derivatives, rest at both ends, the shipped
scenario inside the joint ranges and well conditioned, the optimiser improving on its start."""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.control.excitation import FourierExcitation, excitation_condition, optimize_excitation, relative_std_bound
from scara_mj.control.trajectory import PlanError
from scara_mj.model.params import preset
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, scenario_trajectory

RNG = np.random.default_rng(0)
TR = FourierExcitation([0.1, -0.2, 0.1], RNG.normal(0, 0.2, (3, 4)), RNG.normal(0, 0.2, (3, 4)), 4.0, cycles=2)


def test_velocity_and_acceleration_are_the_derivatives():
    t = np.linspace(0.1, 7.9, 50)
    h = 1e-6
    q1, qd1, qdd1 = TR.sample_many(t - h)
    q2, qd2, qdd2 = TR.sample_many(t + h)
    _, qd, qdd = TR.sample_many(t)
    np.testing.assert_allclose((q2 - q1) / (2 * h), qd, atol=1e-7)
    np.testing.assert_allclose((qd2 - qd1) / (2 * h), qdd, atol=1e-6)


def test_every_period_starts_and_ends_at_rest_at_q0():
    for t in (0.0, 4.0, 8.0):
        q, qd, qdd = TR.sample(t)
        np.testing.assert_allclose(q, [0.1, -0.2, 0.1], atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    assert TR.duration == 8.0


def test_the_shipped_excitation_is_in_range_and_well_conditioned():
    sc = load_scenario(scenario_path("excitation"))
    traj, q0 = scenario_trajectory(sc)  # checks the joint ranges
    seg = traj.segments[0]
    assert excitation_condition(sc.params, seg) < 6.0
    q, qd, qdd = seg.sample_many(np.linspace(0, seg.period, 8000))
    p = sc.params
    assert np.all(q >= p.lower) and np.all(q <= p.upper)
    assert np.abs(qd).max(axis=0)[2] <= 0.61 and np.abs(qd).max(axis=0)[:2].max() <= 1.51
    # the quill at 4x the base frequency: accelerations large enough to weigh its mass
    assert np.sqrt(np.mean(qdd[:, 2] ** 2)) > 1.5
    bound = relative_std_bound(p, seg, 0.002 * np.array(p.force_limits))
    assert bound["M3A"] < 0.005 and max(bound[n] for n in ("ZZ1", "MX2L1", "ZZ2", "M3")) < 0.006


def test_a_joint_at_a_frequency_multiple_still_rests_at_both_ends():
    tr = FourierExcitation(
        [0.1, -0.2, 0.1], RNG.normal(0, 0.2, (3, 4)), RNG.normal(0, 0.2, (3, 4)), 4.0, cycles=1, multiples=(1, 2, 5)
    )
    for t in (0.0, 0.8, 4.0):  # 0.8 s: a period of the 5x joint only
        q, qd, qdd = tr.sample(t)
        np.testing.assert_allclose(qd[2], 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd[2], 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.sample(4.0)[0], [0.1, -0.2, 0.1], atol=1e-12)
    h = 1e-6
    t = np.linspace(0.1, 3.9, 20)
    np.testing.assert_allclose(
        (tr.sample_many(t + h)[0] - tr.sample_many(t - h)[0]) / (2 * h), tr.sample_many(t)[1], atol=1e-7
    )


def test_the_bound_matches_the_spread_of_least_squares_on_synthetic_noise():
    # Monte Carlo of the fit the bound describes: exact regressor, white force noise.
    from scara_mj.model.regressor import PARAMETERS, identifiable, parameters, regressor

    p = preset("paper")
    tr = FourierExcitation([0.3, 0.4, 0.1], RNG.normal(0, 0.3, (3, 4)), RNG.normal(0, 0.3, (3, 4)), 4.0, cycles=1)
    noise = np.array([0.01, 0.006, 0.06])
    n = 800
    bound = relative_std_bound(p, tr, noise, rate=n / tr.duration, samples=n)
    names, T = identifiable(p.gravity)
    idx = [PARAMETERS.index(k) for k in names]
    t = np.linspace(0.0, tr.duration, n, endpoint=False)
    Y = regressor(*tr.sample_many(t), p.gravity)[..., idx]
    theta = T @ parameters(p)
    A = (Y / noise[None, :, None]).reshape(-1, len(idx))
    rng = np.random.default_rng(1)
    est = [
        np.linalg.lstsq(
            A, ((Y @ theta) + rng.normal(0, 1, (n, 3)) * noise).reshape(-1) / np.tile(noise, n), rcond=None
        )[0]
        for _ in range(300)
    ]
    spread = np.std(est, axis=0) / np.abs(theta).clip(1e-300)
    for k in ("ZZ1", "M3A", "K3"):
        j = names.index(k)
        assert spread[j] == pytest.approx(bound[k], rel=0.15), k


def test_the_optimiser_improves_on_its_start():
    p = preset("paper")
    start, _ = optimize_excitation(p, harmonics=3, period=6.0, seed=1, max_iter=1)
    tr, c = optimize_excitation(p, harmonics=3, period=6.0, seed=1, max_iter=400)
    assert c < 0.5 * excitation_condition(p, start)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"period": 0.0}, "period"),
        ({"cycles": 0}, "cycles"),
        ({"a": np.zeros((2, 3))}, "3 rows"),
        ({"multiples": (1, 0, 1)}, "multiples"),
        ({"multiples": (1, 2)}, "multiples"),
        ({"multiples": (1, 1.5, 1)}, "multiples"),
    ],
)
def test_bad_coefficients_are_refused(kw, match):
    args = dict(q0=[0, 0, 0.1], a=np.zeros((3, 3)), b=np.zeros((3, 3)), period=5.0)
    args.update(kw)
    with pytest.raises(PlanError, match=match):
        FourierExcitation(**args)
