"""What a new user's trial of issue 33's fixes still found: two outputs of one command that
are the same file, a replaced file's permissions widened, tolerances and addresses checked
only after the work, logs that are no archive or have no rows, and refusals that did not name
the option as typed. Each case is one line and exit 2 (and, where a file is at stake, its
bytes or its mode compared before and after)."""

from __future__ import annotations

import os
import socket
import stat
from pathlib import Path

import pytest
from test_output_paths import one_line, run

from scara_mj.apps import cli
from scara_mj.atomic import (
    OutputSet,
    atomic_path,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_output_path,
)


# ---- 1: two outputs of one command that are the same file ---------------------------------------
def test_output_set_compares_files_not_names(tmp_path):
    (tmp_path / "a.toml").write_text("a")
    os.link(tmp_path / "a.toml", tmp_path / "hard.toml")
    (tmp_path / "soft.json").symlink_to("a.toml")
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "up").symlink_to("..")
    same = [
        tmp_path / "a.toml",
        tmp_path / "hard.toml",
        tmp_path / "soft.json",
        tmp_path / "dir" / "up" / "a.toml",
        tmp_path / "dir" / ".." / "a.toml",
    ]
    for other in same:
        outs = OutputSet()
        check_output_path(tmp_path / "a.toml", option="--out", outputs=outs)
        with pytest.raises(ValueError) as e:
            check_output_path(other, option="--report", outputs=outs)
        assert str(e.value) == (
            f"--out {str(tmp_path / 'a.toml')!r} and --report {str(other)!r} are the same file: one output would "
            "overwrite the other; give them different paths"
        )
    # a new path twice (neither exists yet) is the same file too; two different files are not
    outs = OutputSet()
    check_output_path(tmp_path / "new.toml", option="--out", outputs=outs)
    with pytest.raises(ValueError, match=r"^--out .*new\.toml' and --report .*new\.toml' are the same file"):
        check_output_path(tmp_path / "dir" / ".." / "new.toml", option="--report", outputs=outs)
    check_output_path(tmp_path / "other.json", option="--report", outputs=outs)


IDENTIFY_SAME = [
    ("--out and --report", ["--out", "P", "--report", "P"], "--out 'P' and --report 'P'"),
    ("--report through a link", ["--out", "P", "--report", "L"], "--out 'P' and --report 'L'"),
    (
        "--report and --figure",
        ["--out", "q.toml", "--report", "f.png", "--check", "LOG", "--figure", "f"],
        "--report 'f.png' and --figure 'f.png'",
    ),
]


@pytest.mark.parametrize("name, args, text", IDENTIFY_SAME, ids=[c[0] for c in IDENTIFY_SAME])
def test_identify_refuses_two_outputs_that_are_one_file(tmp_path, capsys, monkeypatch, name, args, text):
    monkeypatch.chdir(tmp_path)
    Path("log.npz").write_bytes(b"not read: refused before")
    Path("L").symlink_to("P")
    before = sorted(os.listdir("."))
    rc, err = run(["identify", "log.npz", *[{"LOG": "log.npz"}.get(a, a) for a in args]], capsys)
    one_line(rc, err, f"scara-mj identify: error: {text} are the same file")
    assert sorted(os.listdir(".")) == before  # nothing written


def test_errata_refuses_a_page_that_is_its_own_figure(tmp_path, capsys):
    """``--write E/paper_gravity.png`` with ``E/figures -> .``: the figure is the page."""
    (tmp_path / "E").mkdir()
    (tmp_path / "E" / "figures").symlink_to(".")
    page = tmp_path / "E" / "paper_gravity.png"
    rc, err = run(["errata", "--write", page], capsys)
    one_line(
        rc,
        err,
        f"--write {str(page)!r} and --write's figure {str(tmp_path / 'E' / 'figures' / 'paper_gravity.png')!r} "
        "are the same file",
    )
    assert os.listdir(tmp_path / "E") == ["figures"]


# ---- 2: a replaced file keeps its permissions -----------------------------------------------------
@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_the_atomic_writers_keep_the_mode_of_the_file_they_replace(tmp_path, umask_022):
    secret = tmp_path / "secret.json"
    secret.write_text("old")
    os.chmod(secret, 0o600)
    atomic_write_json(secret, {"new": 1})
    assert secret.read_text() == '{\n  "new": 1\n}' and _mode(secret) == 0o600
    # through a symbolic link: the file it points to keeps its mode (the link is a link)
    shared = tmp_path / "shared.txt"
    shared.write_text("old")
    os.chmod(shared, 0o2750)  # set-group-id too: every mode bit is kept
    (tmp_path / "link.txt").symlink_to("shared.txt")
    atomic_write_text(tmp_path / "link.txt", "new")
    assert shared.read_text() == "new" and _mode(shared) == 0o2750
    # a new file gets the umask's mode, 0o666 & ~0o022
    atomic_write_bytes(tmp_path / "new.bin", b"x")
    assert _mode(tmp_path / "new.bin") == 0o644
    # a writer given the temporary (the video's path): the same
    video = tmp_path / "v.mp4"
    video.write_bytes(b"old")
    os.chmod(video, 0o640)
    with atomic_path(video, keep_suffix=True) as tmp:
        tmp.write_bytes(b"new")
    assert video.read_bytes() == b"new" and _mode(video) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.txt", "new.bin", "secret.json", "shared.txt", "v.mp4"]


def test_a_command_replacing_a_private_file_keeps_it_private(tmp_path, capsys, umask_022):
    out = tmp_path / "model.xml"
    out.write_text("old")
    os.chmod(out, 0o600)
    rc, err = run(["model", "--out", out], capsys)
    assert rc == 0, err
    assert out.read_text().startswith("<mujoco") and _mode(out) == 0o600


# ---- 3: validate's tolerance ------------------------------------------------------------------------
@pytest.mark.parametrize("tol", ["nan", "-1", "0", "inf"])
def test_validate_refuses_a_tolerance_that_is_not_finite_and_positive(capsys, monkeypatch, tol):
    import scara_mj.model.validate as val

    monkeypatch.setattr(val, "_check_params", lambda *a, **k: pytest.fail("validated with --tol " + tol))
    rc, err = run(["validate", "--samples", "3", "--tol", tol], capsys)
    shown = repr(float(tol))
    one_line(rc, err, f"scara-mj validate: error: --tol = {shown}: must be a finite number > 0")


@pytest.mark.parametrize("tol", [float("nan"), -1.0, 0, float("inf"), True, "1e-9"])
def test_cross_validate_refuses_the_same_tolerances(tol):
    from scara_mj.model.validate import cross_validate

    with pytest.raises(ValueError, match=r"^tol = .*: must be a finite number > 0"):
        cross_validate(samples=1, tol=tol)


# ---- 4: an address that cannot be served on, refused before the run ---------------------------------
HOLD = (
    '[controller]\nname = "pd"\n[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.04\n'
    "[sim]\nduration = 0.05\n"
)


def test_simulate_view_refuses_a_port_in_use_before_the_run(tmp_path, capsys):
    (tmp_path / "hold.toml").write_text(HOLD)
    out = tmp_path / "out"
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        argv = ["simulate", tmp_path / "hold.toml", "--out", out, "--view", "--port", port, "--no-progress"]
        rc, err = run(argv, capsys)
    one_line(rc, err, f"cannot serve on host '127.0.0.1', port {port}: ", "choose another --host or --port")
    assert not out.exists()  # refused before the run


def test_simulate_view_refuses_an_address_not_of_this_machine_before_the_run(tmp_path, capsys):
    """192.0.2.1 is TEST-NET-1 (RFC 5737): no machine has it, so it cannot be bound."""
    (tmp_path / "hold.toml").write_text(HOLD)
    out = tmp_path / "out"
    rc, err = run(["simulate", tmp_path / "hold.toml", "--out", out, "--view", "--host", "192.0.2.1"], capsys)
    one_line(rc, err, "cannot serve on host '192.0.2.1', port 8765: ", "choose another --host or --port")
    assert not out.exists()


def test_a_serve_that_fails_after_the_run_says_where_the_log_is(tmp_path, capsys, monkeypatch):
    import scara_mj.outputs.viewer as viewer

    def refuse(*a, **k):
        raise ValueError("cannot serve on host '127.0.0.1', port 1: taken meanwhile")

    monkeypatch.setattr(viewer, "ViewerServer", refuse)
    (tmp_path / "hold.toml").write_text(HOLD)
    out = tmp_path / "out"
    rc, err = run(["simulate", tmp_path / "hold.toml", "--out", out, "--view", "--port", "0", "--no-progress"], capsys)
    assert rc == 2 and (out / "log.npz").is_file(), err
    assert err.splitlines()[-1] == (
        "scara-mj simulate: error: cannot serve on host '127.0.0.1', port 1: taken meanwhile; "
        f"the run's log is {out / 'log.npz'} (scara-mj view serves it)"
    )


# ---- 5: a single NumPy array (.npy) named .npz --------------------------------------------------------
NPY_CASES = [
    ("view", ["view", "LOG", "--export", "p.html"]),
    ("render", ["render", "LOG", "--out", "v.gif", "--no-progress"]),
    ("identify", ["identify", "LOG", "--out", "p.toml"]),
    ("identify --check", ["identify", "GOOD", "--check", "LOG", "--out", "p.toml"]),
]


@pytest.mark.parametrize("name, argv", NPY_CASES, ids=[c[0] for c in NPY_CASES])
def test_a_npy_file_named_npz_is_one_line(tmp_path, capsys, monkeypatch, name, argv):
    import numpy as np

    monkeypatch.chdir(tmp_path)
    with open("plain.npz", "wb") as f:  # np.save would append .npy to the name
        np.save(f, np.zeros((10, 3)))
    good = tmp_path / "good.csv"  # a log identify reads, for --check's case (refused before the fit)
    t = np.arange(300) * 1e-3
    rows = np.column_stack([t, np.sin(t[:, None] * [1, 2, 3]), np.cos(t[:, None] * [1, 2, 3])])
    good.write_text("t,q1,q2,q3,tau1,tau2,tau3\n" + "\n".join(",".join(map(repr, r)) for r in rows.tolist()))
    rc, err = run([{"LOG": "plain.npz", "GOOD": good}.get(a, a) for a in argv], capsys)
    one_line(rc, err, f"scara-mj {argv[0]}: error: log 'plain.npz': a single NumPy array (.npy), not an .npz archive")
    assert sorted(os.listdir(".")) == ["good.csv", "plain.npz"]


def test_read_npz_says_a_npy_file_is_no_archive(tmp_path):
    import numpy as np

    from scara_mj.sim.log import read_npz

    path = tmp_path / "x.npz"
    with open(path, "wb") as f:
        np.save(f, np.arange(4.0))
    with pytest.raises(ValueError) as e:
        read_npz(path)
    assert str(e.value) == f"log {str(path)!r}: a single NumPy array (.npy), not an .npz archive of a log"


# ---- 6: a log with no rows -------------------------------------------------------------------------
EMPTY_CASES = [
    ("view", ["view", "LOG", "--export", "p.html"]),
    ("render", ["render", "LOG", "--out", "v.gif", "--no-progress"]),
    ("identify", ["identify", "LOG", "--out", "p.toml"]),
]


@pytest.mark.parametrize("name, argv", EMPTY_CASES, ids=[c[0] for c in EMPTY_CASES])
def test_a_log_with_no_rows_is_refused_naming_it(tmp_path, capsys, monkeypatch, name, argv):
    import json

    import numpy as np

    from scara_mj.sim.log import LOG_COLUMNS

    monkeypatch.chdir(tmp_path)
    arrays = {k: np.zeros((0,) if c is None else (0, c)) for k, c in LOG_COLUMNS.items()}
    arrays["meta_json"] = np.array(json.dumps({"meta": {}, "events": []}))
    np.savez(tmp_path / "empty.npz", **arrays)
    rc, err = run([{"LOG": "empty.npz"}.get(a, a) for a in argv], capsys)
    assert one_line(rc, err) == f"scara-mj {argv[0]}: error: log 'empty.npz': no rows"
    assert os.listdir(".") == ["empty.npz"]


def test_a_csv_log_with_a_header_and_no_rows_is_refused_naming_it(tmp_path, capsys):
    log = tmp_path / "head.csv"
    log.write_text("t,q1,q2,q3,tau1,tau2,tau3\n")
    rc, err = run(["identify", log, "--out", tmp_path / "p.toml"], capsys)
    assert one_line(rc, err) == f"scara-mj identify: error: log {str(log)!r}: no rows"


# ---- 7 and 9: an output whose folder is blocked names the option -----------------------------------
@pytest.mark.parametrize("kind", ["file", "fifo"])
def test_errata_refuses_a_figures_folder_that_is_not_one(tmp_path, capsys, kind):
    (tmp_path / "E").mkdir()
    blocker = tmp_path / "E" / "figures"
    blocker.write_text("x") if kind == "file" else os.mkfifo(blocker)
    rc, err = run(["errata", "--write", tmp_path / "E" / "e.md"], capsys)
    one_line(
        rc,
        err,
        f"scara-mj errata: error: --write {str(blocker / 'paper_gravity.png')!r}: output folder {str(blocker)!r} "
        "is not writable",
    )
    assert os.listdir(tmp_path / "E") == ["figures"]
    assert (stat.S_ISREG if kind == "file" else stat.S_ISFIFO)(os.lstat(blocker).st_mode)


def test_an_export_into_a_file_names_the_option(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("log.npz").write_bytes(b"x")
    rc, err = run(["view", "log.npz", "--export", "log.npz/x.html"], capsys)
    assert one_line(rc, err) == (
        "scara-mj view: error: --export 'log.npz/x.html': output folder 'log.npz' is not writable: it is a file, "
        "not a folder (give a folder; it is made if missing)"
    )
    assert Path("log.npz").read_bytes() == b"x"


# ---- 8: identify --help on --cutoff-hz --------------------------------------------------------------
def test_identify_help_does_not_call_the_default_the_nyquist_frequency():
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    text = " ".join(sub.choices["identify"].format_help().split())
    assert "Nyquist frequency (20 Hz)" not in text
    assert (
        "--cutoff-hz CUTOFF_HZ zero-phase low-pass cutoff, Hz: > 0 and below the log's Nyquist frequency (half "
        "its sampling rate) (default 20.0)"
    ) in text


# ---- 9: the video options named as typed --------------------------------------------------------------
VIDEO_CASES = [
    (["--size", "0x0"], "--size: width = 0 must be an integer in [64, 1280] px"),
    (["--size", "abc"], "--size = 'abc': expected WIDTHxHEIGHT, e.g. 640x480"),
    (["--size", "320x250"], "--size = 320x250: width and height must be multiples of 16 (H.264 blocks)"),
    (["--fps", "nan"], "--fps = nan must lie in [1, 120]"),
    (["--fps", "0"], "--fps = 0.0 must lie in [1, 120]"),
]


@pytest.mark.parametrize("command", ["render", "demo", "simulate"])
@pytest.mark.parametrize("args, text", VIDEO_CASES, ids=[" ".join(c[0]) for c in VIDEO_CASES])
def test_the_video_options_are_named_as_typed(tmp_path, capsys, monkeypatch, command, args, text):
    monkeypatch.chdir(tmp_path)
    Path("log.npz").write_bytes(b"not read: refused before")
    argv = {
        "render": ["render", "log.npz", "--out", "v.gif"],
        "demo": ["demo", "--out", "d"],
        "simulate": ["simulate", "paper_path", "--out", "d", "--video"],
    }[command]
    rc, err = run([*argv, *args, "--no-progress"], capsys)
    assert one_line(rc, err) == f"scara-mj {command}: error: {text}"
    assert os.listdir(".") == ["log.npz"]


def test_check_video_options_names_the_fields_by_default():
    from scara_mj.outputs.render import VideoOptions, check_video_options

    with pytest.raises(ValueError, match=r"^fps = nan must lie in \[1, 120\]$"):
        check_video_options(VideoOptions(fps=float("nan")))
    with pytest.raises(ValueError, match=r"^size: width = 0 must be"):
        check_video_options(VideoOptions(width=0))


# ---- 10: an empty --host ------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["view", "simulate"])
def test_an_empty_host_is_refused_not_served_on_every_interface(tmp_path, capsys, monkeypatch, command):
    monkeypatch.setattr(cli.simulate, "serve_until_interrupted", lambda server: pytest.fail(f"served on {server.url}"))
    (tmp_path / "hold.toml").write_text(HOLD)
    (tmp_path / "log.npz").write_bytes(b"not read: refused before")
    argv = {
        "view": ["view", tmp_path / "log.npz"],
        "simulate": ["simulate", tmp_path / "hold.toml", "--out", tmp_path / "out", "--view", "--no-progress"],
    }[command]
    rc, err = run([*argv, "--host", "", "--port", "0"], capsys)
    assert one_line(rc, err) == (
        f"scara-mj {command}: error: --host: empty; give 127.0.0.1 (default), ::1, or an address to serve on"
    )
    assert sorted(os.listdir(tmp_path)) == ["hold.toml", "log.npz"]


def test_viewer_server_refuses_an_empty_host():
    from scara_mj.outputs.viewer import ViewerServer

    with pytest.raises(ValueError, match=r"^host: empty; give 127\.0\.0\.1 \(default\), ::1, or an address"):
        ViewerServer("<p>page</p>", host="", port=0)


@pytest.mark.parametrize("typed", ["somewhere/", "."])
def test_an_output_file_option_given_a_folder_is_refused(tmp_path, monkeypatch, typed):
    from scara_mj.apps.cli.common import writable_file

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=r"^--out '.*': a file to write, not a folder"):
        writable_file(typed, "--out")
    assert not (tmp_path / "somewhere").exists()
