"""MuJoCo's step timers switched off for a block (scara_mj.sim.mujoco_timer): the physics is
MuJoCo's to the bit either way (the timers only fill MjData.timer); the bindings' timer is put
back after the block, and a timer the user installed is never taken away."""

import threading

import mujoco
import numpy as np
import pytest

from scara_mj.sim.mujoco_timer import timers_off, timers_state

MODEL = mujoco.MjModel.from_xml_path("models/scara.xml")

# What these tests switch exists only where the bindings install their C timer (MuJoCo 4.0's
# do); a release without one leaves nothing to switch off.
pytestmark = pytest.mark.skipif(timers_state() != "on", reason="these MuJoCo bindings install no step timer")


def _run(n=400):
    d = mujoco.MjData(MODEL)
    d.qpos[:3] = [0.3, -0.5, 0.05]
    d.ctrl[:3] = [1.0, -0.5, 2.0]
    mujoco.mj_step(MODEL, d, n)
    return d


def test_the_state_is_the_same_bit_for_bit_and_only_the_timer_stats_differ():
    assert timers_state() == "on"  # the bindings' default
    on = _run()
    with timers_off():
        assert timers_state() == "off"
        off = _run()
    assert timers_state() == "on"  # put back
    for f in ("qpos", "qvel", "qacc", "qfrc_actuator", "site_xpos"):
        np.testing.assert_array_equal(getattr(on, f), getattr(off, f), err_msg=f)
    step = int(mujoco.mjtTimer.mjTIMER_STEP)
    assert on.timer[step].duration > 0.0 and on.timer[step].number == 400
    assert off.timer[step].duration == 0.0  # no clock read


def test_nested_and_concurrent_blocks_share_one_switch():
    seen = []
    with timers_off():
        with timers_off():
            assert timers_state() == "off"
        assert timers_state() == "off"  # the outer block still holds it

        def worker():
            with timers_off():
                seen.append(timers_state())

        t = threading.Thread(target=worker)
        t.start()
        t.join()
        assert timers_state() == "off"  # the thread's block ended; ours has not
    assert seen == ["off"] and timers_state() == "on"


def test_a_timer_the_user_installed_is_left_alone():
    calls = []

    def clock():
        calls.append(1)
        return float(len(calls))

    mujoco.set_mjcb_time(clock)
    try:
        with timers_off():
            assert timers_state() == "user"
            _run(3)
        assert calls  # still called inside the block
        assert mujoco.get_mjcb_time() is clock
    finally:
        mujoco.set_mjcb_time(None)
    assert timers_state() == "on"


def test_the_command_line_runs_its_commands_with_the_timers_off_but_bench_as_shipped(monkeypatch):
    from scara_mj.apps import cli

    seen = {}

    def record(name):
        def command(args):
            seen[name] = timers_state()
            return 0

        return command

    monkeypatch.setattr(cli.model, "_cmd_errata", record("errata"))
    monkeypatch.setattr(cli.study, "_cmd_bench", record("bench"))
    assert cli.main(["errata"]) == 0
    assert cli.main(["bench", "--quick", "--no-progress"]) == 0
    assert seen == {"errata": "off", "bench": "on"}
    assert timers_state() == "on"  # put back after the command
