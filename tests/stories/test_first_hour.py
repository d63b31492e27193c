"""What a new user hit in the first hour (issue 23): each item, as the user meets it. The CLI
items run the installed console script in a subprocess, as a user runs it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from scara_mj.atomic import LOCK_NAME
from scara_mj.control.trajectory import Quintic, Trajectory
from scara_mj.model.linearize import holding_force, linearize
from scara_mj.model.params import preset
from scara_mj.scenarios import scenario_path
from scara_mj.sim.core import Simulation
from scara_mj.sim.log import compute_metrics
from scara_mj.sim.scenario import load_scenario, run

SCRIPT = Path(sys.executable).with_name("scara-mj")
P = preset("paper")


def scara(*argv, cwd=None, timeout=600, env=None):
    """The console script as a user runs it: stderr is a pipe, not a terminal."""
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "scara_mj.apps.cli"]
    return subprocess.run([*exe, *map(str, argv)], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


def one_line_error(r, *words):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("fixed") / "run"
    r = scara("simulate", "paper_fixed_point", "--out", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    return out / "log.npz"


# ---- wrong or silent results -------------------------------------------------------------------
def test_a_duration_shorter_than_the_plan_is_refused(tmp_path):
    text = scenario_path("standard_cycle").read_text().replace("blend = 1.0", 'blend = 1.0\ntiming = "quintic"')
    f = tmp_path / "cycle_quintic.toml"
    f.write_text(text)
    r = scara("simulate", f, "--out", tmp_path / "out", "--no-progress")
    one_line_error(r, "cycle_quintic.toml", "[sim] duration = 1 s", "shorter than", "plan")
    assert not (tmp_path / "out").exists()
    # every trajectory type: a hold of 2 s with a 1 s run
    f2 = tmp_path / "hold.toml"
    f2.write_text('[trajectory]\ntype = "hold"\ntarget = [0.1, 0.2, 0.05]\nduration = 2.0\n[sim]\nduration = 1.0\n')
    one_line_error(scara("simulate", f2, "--out", tmp_path / "o2"), "shorter than the hold plan (2 s)")


def test_the_final_error_is_measured_against_the_plans_end():
    q0, qf = np.array([0.0, 0.3, 0.05]), np.array([0.8, 0.9, 0.1])
    traj = Trajectory([Quintic(q0, qf, 1.0)])
    log = Simulation(P, "computed_torque", traj, duration=0.5, engine="python").run()  # cut mid-move
    m = compute_metrics(log, P)
    truth = np.abs(log.q[-1] - qf)  # the closed form's end point, not q_ref at the cut
    np.testing.assert_allclose(m["final_error_rad_rad_m"], truth, rtol=0, atol=1e-15)
    assert truth[0] > 0.1 and m["stopped_before_plan_end"] is True and m["plan_duration_s"] == 1.0
    whole = compute_metrics(Simulation(P, "computed_torque", traj, engine="python").run(), P)
    assert whole["stopped_before_plan_end"] is False and max(whole["final_error_rad_rad_m"]) < 1e-4


def test_video_messages_report_what_was_written(sim_log, tmp_path):
    r = scara("render", sim_log, "--out", tmp_path / "v.gif", "--size", "320x240", "--fps", "10", "--no-progress")
    assert r.returncode == 0, r.stderr
    g = iio.imread(tmp_path / "v.gif")
    # a GIF asked for is a video of its own: its --size (a preview beside a video is halved)
    assert f"{len(g)} frames {g.shape[2]}x{g.shape[1]} at 5 fps" in r.stdout and g.shape[1:3] == (240, 320)
    out = tmp_path / "sim"
    r = scara(
        "simulate",
        "paper_fixed_point",
        "--out",
        out,
        "--video",
        "--size",
        "160x128",
        "--fps",
        "8",
        "--camera",
        "top",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr
    v, g = iio.imread(out / "video.mp4"), iio.imread(out / "preview.gif")
    assert v.shape[1:3] == (128, 160) and g.shape[1:3] == (64, 80)
    assert f"video.mp4: {len(v)} frames 160x128 at 8 fps" in r.stdout
    assert f"preview.gif: {len(g)} frames 80x64 at 4 fps" in r.stdout


@pytest.mark.parametrize("env_id", ["scara_mj/ScaraReach-v0", "scara_mj/ScaraPickPlace-v0"])
def test_env_render_without_render_mode_warns_and_clipping_warns_once(env_id):
    gymnasium = pytest.importorskip("gymnasium")
    import scara_mj.envs  # noqa: F401

    env = gymnasium.make(env_id, action_mode="torque").unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    twin = gymnasium.make(env_id, action_mode="torque").unwrapped
    twin.reset(seed=0)
    with pytest.warns(UserWarning, match="outside the action space"):
        o1, *_ = env.step(np.array([5.0, -3.0, 0.5]))
    o2, *_ = twin.step(np.array([1.0, -1.0, 0.5]))
    np.testing.assert_array_equal(o1, o2)  # clipped to the space, exactly
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.array([5.0, 0.0, 0.0]))  # said once per environment
    env.close()
    twin.close()


def test_linearize_takes_a_preset_name_and_refuses_q_outside_the_ranges():
    q = [0.2, 0.7, 0.1]
    A1, B1 = linearize("paper", q)
    A2, B2 = linearize(P, q)
    np.testing.assert_array_equal(A1, A2)
    np.testing.assert_array_equal(B1, B2)
    with pytest.raises(ValueError, match=r"d3 = 1 m lies outside its range \[0, 0.25\] m"):
        linearize("paper", [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="theta2"):
        holding_force(P, [0.0, 3.0, 0.1])
    with pytest.raises(ValueError, match="preset = 'nope'"):
        linearize("nope", q)
    with pytest.raises(ValueError, match="expected ScaraParams or a preset name"):
        linearize(3, q)


# ---- tracebacks and unclear refusals -----------------------------------------------------------
def test_every_command_reads_a_bad_log_the_same_way(sim_log, tmp_path):
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(sim_log.read_bytes()[:3000])
    text = tmp_path / "text.npz"
    text.write_text("t,q1\n0,1\n")
    for bad, why in ((trunc, "truncated or damaged"), (text, "not a NumPy .npz archive")):
        one_line_error(scara("identify", bad, "--out", tmp_path / "p.toml"), str(bad), why)
        one_line_error(scara("identify", sim_log, "--out", tmp_path / "p.toml", "--check", bad), str(bad), why)
        one_line_error(scara("render", bad, "--out", tmp_path / "v.mp4"), str(bad), why)
    assert not (tmp_path / "p.toml").exists()


@pytest.fixture(scope="module")
def excitation_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("exc") / "run"
    r = scara("simulate", "excitation", "--out", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    return out / "log.npz"


def test_identify_refusals_say_what_is_wrong(excitation_log, tmp_path):
    # --hold sample on a log of this package: its forces are held, and the refusal says so
    line = one_line_error(
        scara("identify", excitation_log, "--out", tmp_path / "p.toml", "--hold", "sample"), "--hold zoh"
    )
    assert "identify: error: identify:" not in line and "another robot" not in line
    # a NaN in the --check log names that log, the row and the column
    import zipfile

    z = dict(np.load(excitation_log))
    z["tau"] = z["tau"].copy()
    z["tau"][123, 1] = np.nan
    nan_log = tmp_path / "nan.npz"
    np.savez(nan_log, **z)
    assert zipfile.is_zipfile(nan_log)
    one_line_error(
        scara("identify", excitation_log, "--out", tmp_path / "p.toml", "--check", nan_log),
        str(nan_log),
        "non-finite tau at row 123",
    )
    # an unwritable figure folder is refused before the work, naming the folder
    blocker = tmp_path / "ro"
    blocker.write_text("a file, not a folder")
    line = one_line_error(
        scara(
            "identify",
            excitation_log,
            "--out",
            tmp_path / "p.toml",
            "--check",
            excitation_log,
            "--figure",
            blocker / "fig",
        ),
        "not writable",
    )
    assert ".tmp" not in line and not (tmp_path / "p.toml").exists()


def test_time_optimal_points_are_named_as_the_user_wrote_them(tmp_path):
    def run(traj):
        f = tmp_path / "to.toml"
        f.write_text('[trajectory]\ntype = "time_optimal"\nq0 = [0.0, 1.0, 0.05]\n' + traj)
        return scara("simulate", f, "--out", tmp_path / "o")

    line = one_line_error(
        run("points = [[0.5, 1.0, 0.05], [0.5, 2.7, 0.05]]\n"),
        "[trajectory] points[1]: theta2 = 2.7 rad lies outside its range",
    )
    assert " s = " not in line
    line = one_line_error(
        run('space = "tool"\npoints = [[0.2, 0.0, 0.05], [0.5, 0.1, 0.05]]\n'),
        "points[1] = [0.5, 0.1, 0.05]",
        "out of reach",
    )
    # a line between two reachable points that leaves the reach: between which points, and how far
    one_line_error(
        run('space = "tool"\npoints = [[0.2, 0.05, 0.05], [-0.2, 0.05, 0.05]]\n'),
        "between points[0] and points[1]",
        "% of the way",
    )


def test_an_output_path_that_is_a_file_is_said_to_be_a_file(tmp_path):
    f = tmp_path / "taken"
    f.write_text("x")
    one_line_error(scara("simulate", "paper_fixed_point", "--out", f), "is a file, not a folder")


def test_environment_errors_name_the_shipped_scenario_not_a_path():
    gymnasium = pytest.importorskip("gymnasium")
    import scara_mj.envs  # noqa: F401

    with pytest.raises(ValueError) as e:
        gymnasium.make("scara_mj/ScaraReach-v0", control_rate=-5)
    msg = str(e.value)
    assert msg.startswith("shipped scenario 'reach': [sim] control_rate = -5.0") and "site-packages" not in msg
    assert "/" not in msg.split(":")[0]


def test_a_dead_runs_temporaries_are_removed_when_its_folder_is_taken_over(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()  # a pid that has exited
    (out / LOCK_NAME).write_text(dead)
    left = [out / f".video.{dead}.tmp.mp4", out / f".log.npz.{dead}.tmp"]
    for p in left:
        p.write_bytes(b"half a file")
    mine = out / ".keep.123456789.tmp"  # another process's: not touched
    mine.write_bytes(b"")
    r = scara("simulate", "paper_fixed_point", "--out", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    assert not any(p.exists() for p in left) and mine.exists() and (out / "log.npz").exists()


def test_error_formats_are_one(tmp_path):
    for body, where in (
        ('[trajectory]\ntype = "hold"\ntarget = "up"\nduration = 1.0\n', "[trajectory] target"),
        ('[trajectory]\ntype = "hold"\ntarget = [0, 0, 0]\nduration = 1.0\n[sim]\nseed = -1\n', "[sim] seed"),
        (
            '[params]\nlink1_mass = "heavy"\n[trajectory]\ntype = "hold"\ntarget = [0, 0, 0]\nduration = 1.0\n',
            "[params]",
        ),
        ('[params]\npreset = 5\n[trajectory]\ntype = "hold"\ntarget = [0, 0, 0]\nduration = 1.0\n', "[params] preset"),
    ):
        f = tmp_path / "bad.toml"
        f.write_text(body)
        line = one_line_error(scara("simulate", f, "--out", tmp_path / "o"))
        assert f"{f}: {where}" in line, line


# ---- feedback and help ------------------------------------------------------------------------
def test_the_first_compilation_is_announced_once(capsys):
    numba = pytest.importorskip("numba")
    from scara_mj._numba import COMPILING_NOTICE, announce_compiling

    @numba.njit(cache=False)
    def f(x):
        return x + 1

    @numba.njit(cache=False)
    def g(x):
        return f(x) * 2

    with announce_compiling():
        assert g(1) == 4 and g(1.5) == 5.0  # two signatures, nested compilations
    assert capsys.readouterr().err.count(COMPILING_NOTICE) == 1

    @numba.njit(cache=False)
    def h(x):
        return x - 1

    assert h(2) == 1  # outside the block: nothing said
    assert capsys.readouterr().err == ""


def test_progress_bars_stay_out_of_logs(tmp_path):
    r = scara("simulate", "paper_path", "--out", tmp_path / "o")  # no --no-progress; stderr is a pipe
    assert r.returncode == 0 and "\r" not in r.stderr and "step/s" not in r.stderr


def test_list_keeps_its_columns_and_shows_what_sets_presets_apart():
    r = scara("list")
    assert r.returncode == 0
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("  ") and not ln.startswith("    ")]
    scen = rows[: len([ln for ln in rows if "pick_and_place" in ln or "_" in ln.split()[0]])]
    starts = {ln.index(ln.split()[1], len(ln.split()[0]) + 2) for ln in scen if len(ln.split()) > 2}
    assert len(starts) == 1  # every type starts in the same column
    long = next(ln for ln in rows if ln.split()[0] == "pick_and_place_unknown_payload")
    assert long.split()[1] == "pick_and_place"
    presets = {m.group(1): m.group(2) for m in re.finditer(r"^  (\w+): .*\n    (.*)$", r.stdout, re.M)}
    assert set(presets) == {"paper", "thin_rod", "realistic", "industrial"}
    assert len(set(presets.values())) == 4  # no two presets print the same line
    assert "inertias I1 0.00187" in presets["paper"] and "I1 0.000469" in presets["thin_rod"]
    assert "damping 0.02, 0.02, 0.5" in presets["realistic"]


def test_help_states_defaults_and_ranges():
    r = scara("cycle", "--help")
    assert "(default renders/cycle)" in " ".join(r.stdout.split()) and "(default 0.2)" in r.stdout
    text = " ".join(scara("render", "--help").stdout.split())
    assert "width in [64, 1280], height in [48, 960] px" in text
    from scara_mj.apps import cli

    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        help_text = " ".join(sp.format_help().split())
        for a in sp._actions:
            if a.option_strings and a.default not in (None, False, "==SUPPRESS=="):
                assert "default" in (a.help or "").lower() or f"(default {a.default})" in help_text, (name, a.dest)


def test_figures_are_thinned_but_keep_their_peaks(tmp_path):
    from scara_mj.outputs.plots import MAX_POINTS, save_figure, subplots, thin

    t = np.linspace(0.0, 100.0, 1_000_001)
    y = np.sin(t) * np.exp(-t / 50)
    y[777_777] = 9.0  # a one-sample spike must stay visible
    ts, ys = thin(t, y)
    assert len(ts) <= MAX_POINTS + 2 and ys.max() == 9.0 and ys.min() == y.min()
    assert ts[0] == t[0] and ts[-1] == t[-1] and np.all(np.diff(ts) > 0)
    fig, ax = subplots()
    ax.plot(ts, ys)
    svg = save_figure(fig, tmp_path / "f", formats=("svg",))[0]
    assert svg.stat().st_size < 2_000_000


def test_the_overview_camera_frames_the_task(tmp_path):
    """The video's overview frames the run: every task point projects inside the image, and
    the points span most of it (MuJoCo's own camera, read back from the rendered scene)."""
    import mujoco

    from scara_mj.outputs.render import LiveRenderer, model_for_log, project, task_points

    log = run(load_scenario(scenario_path("pick_and_place_fast")), duration=2.0)
    model, params = model_for_log(log)
    pts = task_points(log, params)
    live = LiveRenderer(model, 320, 240, "overview", "fast", frame=pts)
    data = mujoco.MjData(model)
    data.qpos[:] = log.qpos_full[-1]
    mujoco.mj_forward(model, data)
    img = live.render(data)
    uv, front = project(live.scene, pts, 320, 240)
    live.close()
    assert front.all() and img.std() > 10
    assert uv[:, 0].min() >= 0 and uv[:, 0].max() <= 320 and uv[:, 1].min() >= 0 and uv[:, 1].max() <= 240
    span = max((uv[:, 0].max() - uv[:, 0].min()) / 320, (uv[:, 1].max() - uv[:, 1].min()) / 240)
    assert span > 0.8


# ---- the environments' documented rewards and episode end --------------------------------------
def _one_box(tmp_path) -> str:
    f = tmp_path / "one_box.toml"
    f.write_text("""
name = "one_box"
[trajectory]
type = "pick_and_place"
q0 = [0.0, 1.3, 0.0]
dwell = 0.1
[[trajectory.objects]]
name = "box"
pick = [0.22, -0.05]
place = [0.15, 0.15]
[sim]
integrator = "implicitfast"
""")
    return str(f)


def _shaping(obs, a):
    from scara_mj.envs.scara import W_ACT, W_POS, W_VEL

    e, v = obs[6:9] - obs[9:12], obs[3:6]
    return -(W_POS * float(e @ e) + W_VEL * float(v @ v) + W_ACT * float(a @ a))


def test_pick_place_rewards_follow_the_documented_rule(tmp_path):
    pytest.importorskip("gymnasium")
    from scara_mj.envs.scara import GRASP_REWARD, PLACE_BONUS, ScaraPickPlaceEnv

    # residual 0: SDRE follows the plan, the grasp takes hold (+5 in its step), the box is placed (+10 at the end)
    env = ScaraPickPlaceEnv(_one_box(tmp_path), action_mode="residual")
    env.reset(seed=0)
    a = np.zeros(3)
    extras, truncated, terminated, n = [], False, False, 0
    while not (truncated or terminated):
        obs, r, terminated, truncated, info = env.step(a)
        extras.append(r - _shaping(obs, a))
        n += 1
    extras = np.array(extras)
    assert not terminated and truncated and n == env.sim.n_steps  # truncated when the plan's time is up
    big = np.nonzero(np.abs(extras) > 1e-9)[0]
    assert info["objects"][0]["placed"]
    np.testing.assert_allclose(extras[big], [GRASP_REWARD, PLACE_BONUS], rtol=0, atol=1e-9)
    assert big[-1] == n - 1  # the bonus comes in the last step
    grasp_t = next(ev["t"] for ev in env.sim.events if ev["kind"] == "grasp")
    assert abs(big[0] * env.sim.dt - grasp_t) <= env.sim.dt + 1e-12  # in the step of the grasp
    env.close()

    # torque 0: the arm never reaches the box: the grasp misses (-5) and nothing is placed (no bonus)
    env = ScaraPickPlaceEnv(_one_box(tmp_path), action_mode="torque")
    env.reset(seed=0)
    extras = []
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(a)
        extras.append(r - _shaping(obs, a))
        done = term or trunc
    extras = np.array(extras)
    big = extras[np.abs(extras) > 1e-9]
    np.testing.assert_allclose(big, [-GRASP_REWARD], rtol=0, atol=1e-9)
    assert not info["objects"][0]["placed"] and trunc and not term
    env.close()


def test_a_failed_simulation_terminates_with_the_failure_reward():
    pytest.importorskip("gymnasium")
    from scara_mj.envs.scara import FAIL_REWARD, ScaraReachEnv

    env = ScaraReachEnv(action_mode="residual")
    env.reset(seed=1)
    env.step(np.zeros(3))

    class Broken:
        def __call__(self, *a):
            return np.array([np.nan, 0.0, 0.0])

    env.sim.controller.__class__ = type("BrokenSDRE", (type(env.sim.controller),), {"__call__": Broken.__call__})
    obs, r, terminated, truncated, info = env.step(np.zeros(3))
    assert terminated and not truncated and r == FAIL_REWARD and "failed" in info
    assert np.all(np.isfinite(obs))
    env.close()


def test_reach_truncates_at_its_episode_length():
    pytest.importorskip("gymnasium")
    from scara_mj.envs.scara import ScaraReachEnv

    env = ScaraReachEnv(action_mode="residual", control_rate=200.0)
    env.reset(seed=2)
    n, truncated = 0, False
    while not truncated:
        *_, terminated, truncated, _ = env.step(np.zeros(3))
        assert not terminated
        n += 1
    assert n == round(ScaraReachEnv.EPISODE_S * 200.0)
    env.close()
