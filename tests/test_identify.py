"""Identification from a log: a MuJoCo run of the shipped excitation scenario with encoder
quantisation (18 bits a turn on the hinges, 1 um on the quill) and force noise (Gaussian,
0.2 % of each force limit: 0.01 N m, 0.006 N m, 0.06 N)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.model.identify import identify
from scara_mj.scenarios import scenario_path
from scara_mj.sim import runner
from scara_mj.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def excitation_run():
    sc = load_scenario(scenario_path("excitation"))
    return sc, runner.run(sc)


def _measured(sc, log, seed):
    rng = np.random.default_rng(seed)
    step = np.array([2 * np.pi / 2**18, 2 * np.pi / 2**18, 1e-6])
    q = np.round(log.q / step) * step
    tau = log.tau + rng.normal(0.0, 0.002, log.tau.shape) * np.array(sc.params.force_limits)
    return q, tau


@pytest.mark.parametrize("seed", [0, 1])
def test_base_parameters_come_back_within_their_standard_deviations(excitation_run, seed):
    sc, log = excitation_run
    q, tau = _measured(sc, log, seed)
    r = identify(log.t, q, tau, sc.params.gravity)
    truth = r.truth(sc.params)
    z = np.abs(r.estimate - truth) / r.std
    assert z.max() < 3.0, dict(zip(r.names, z.round(2)))
    # The well-excited inertial combinations within 1 % (the quill's M3A and K3 are not yet:
    # its accelerations are small in this excitation; see the closing note).
    for name in ("ZZ1", "MX2L1", "ZZ2", "M3"):
        j = r.names.index(name)
        assert abs(r.estimate[j] - truth[j]) <= 0.01 * abs(truth[j]), name
    assert r.condition < 5 and np.all(r.residual_rms < 0.1)


def test_bad_logs_are_refused_with_what_is_missing(excitation_run):
    sc, log = excitation_run
    with pytest.raises(ValueError, match="too few"):
        identify(log.t[:50], log.q[:50], log.tau[:50])
    q = log.q.copy()
    q[100, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite samples .*row 100"):
        identify(log.t, q, log.tau)
    still = np.tile(log.q[:1], (len(log.t), 1))
    with pytest.raises(ValueError, match="not exciting enough|does not excite"):
        identify(log.t, still, np.zeros_like(log.tau))
    with pytest.raises(ValueError, match="q and tau"):
        identify(log.t, log.q[:, :2], log.tau)
