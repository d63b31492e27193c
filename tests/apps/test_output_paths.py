"""No output destroys an input, nor replaces what is not a regular file (issue 33, items 1, 2,
6 and 10): for every command that reads a file, an output that is that file (the same path,
a symbolic or a hard link to it, or a file of an output folder) is one line and exit 2, and
the input's bytes are unchanged (sha256); a fifo, a socket or a device at an output path is
refused and stays what it was; a symbolic link is written through."""

from __future__ import annotations

import hashlib
import os
import socket
import stat
import urllib.request
from pathlib import Path

import pytest

from scara_mj.apps import cli
from scara_mj.atomic import atomic_write_text, check_output_folder, check_output_path, output_target

HOLD = (
    '[controller]\nname = "pd"\n[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.04\n'
    "[sim]\nduration = 0.05\n"
)
PARAMS = 'preset = "paper"\n'
SWEEP = (
    'scenario = "paper_path"\nmode = "grid"\nduration = 2.0\n'
    '[parameters]\ncontroller = { values = ["pd"] }\npayload_mass = { values = [0.0] }\n'
)


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def run(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.err.strip()


def one_line(rc, err, *words):
    lines = err.splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def log_bytes(tmp_path_factory) -> bytes:
    """The bytes of a short run's log.npz (a 0.05 s hold)."""
    d = tmp_path_factory.mktemp("log")
    (d / "hold.toml").write_text(HOLD)
    assert cli.main(["simulate", str(d / "hold.toml"), "--out", str(d / "run"), "--no-progress"]) == 0
    return (d / "run" / "log.npz").read_bytes()


@pytest.fixture(scope="module")
def exc_bytes(tmp_path_factory) -> bytes:
    """The bytes of a log identify accepts: the first 5 s of the shipped excitation."""
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import load_scenario, run

    path = tmp_path_factory.mktemp("excitation") / "log.npz"
    run(load_scenario(scenario_path("excitation")), duration=5.0).save_npz(path)
    return path.read_bytes()


# ---- item 1: an output that is an input --------------------------------------------------------
# (name, the input's contents, the argv with IN and OUT, the option the message names)
FILE_CASES = [
    ("view", "log", ["view", "IN", "--export", "OUT"], "--export", ".html"),
    ("render", "log", ["render", "IN", "--out", "OUT", "--no-progress"], "--out", ".gif"),
    ("identify --out", "exc", ["identify", "IN", "--out", "OUT"], "--out", ".toml"),
    ("identify --report", "exc", ["identify", "IN", "--out", "p.toml", "--report", "OUT"], "--report", ".json"),
    ("identify --check", "exc", ["identify", "LOG", "--check", "IN", "--out", "OUT"], "--out", ".toml"),
    ("identify --prior", "params", ["identify", "LOG", "--prior", "IN", "--out", "OUT"], "--out", ".toml"),
    ("model", "params", ["model", "--params", "IN", "--out", "OUT"], "--out", ".xml"),
    ("validate", "params", ["validate", "--params", "IN", "--samples", "1", "--json", "OUT"], "--json", ".json"),
    (
        "compare",
        "scenario",
        ["compare", "--scenario", "IN", "--controllers", "pd", "--json", "OUT", "--no-progress"],
        "--json",
        ".json",
    ),
]


def _contents(kind, log_bytes, exc_bytes=b"") -> bytes:
    return {
        "log": log_bytes,
        "exc": exc_bytes,
        "params": PARAMS.encode(),
        "scenario": HOLD.encode(),
        "sweep": SWEEP.encode(),
    }[kind]


def _output_named(inp: Path, how: str, suffix: str) -> Path:
    """The output path that is ``inp``: itself, a symbolic link or a hard link to it."""
    if how == "same":
        return inp
    out = inp.with_name(f"{how}{suffix}")
    if how == "symlink":
        out.symlink_to(inp.name)
    else:
        os.link(inp, out)
    return out


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
@pytest.mark.parametrize("name, kind, argv, option, suffix", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_an_output_file_that_is_an_input_is_refused(
    tmp_path, capsys, log_bytes, exc_bytes, name, kind, argv, option, suffix, how
):
    (tmp_path / "other.npz").write_bytes(exc_bytes)  # a log identify accepts
    inp = tmp_path / f"input{'.npz' if kind in ('log', 'exc') else '.toml'}"
    inp.write_bytes(_contents(kind, log_bytes, exc_bytes))
    before = sha(inp)
    out = _output_named(inp, how, suffix)
    subs = {"IN": inp, "OUT": out, "LOG": tmp_path / "other.npz", "p.toml": tmp_path / "p.toml"}
    rc, err = run([subs.get(a, a) for a in argv], capsys)
    one_line(rc, err, f"{option} {str(out)!r}", f"is the input {str(inp)!r}")
    assert sha(inp) == before
    assert out.is_symlink() == (how == "symlink")
    assert not (tmp_path / "p.toml").exists()


# (name, the input's contents, the argv with IN and DIR, the file of DIR that is the input)
FOLDER_CASES = [
    ("simulate", "scenario", ["simulate", "IN", "--out", "DIR", "--no-progress"], "log.npz"),
    ("simulate metrics", "scenario", ["simulate", "IN", "--out", "DIR", "--no-progress"], "metrics.json"),
    ("simulate --video", "scenario", ["simulate", "IN", "--out", "DIR", "--video", "--no-progress"], "preview.gif"),
    (
        "demo",
        "scenario",
        ["demo", "--scenario", "IN", "--out", "DIR", "--no-video", "--no-figures", "--no-progress"],
        "log.csv",
    ),
    ("sweep", "sweep", ["sweep", "IN", "--out", "DIR", "--workers", "1", "--no-progress"], "summary.json"),
]


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
@pytest.mark.parametrize("name, kind, argv, written", FOLDER_CASES, ids=[c[0] for c in FOLDER_CASES])
def test_an_output_folder_whose_file_is_an_input_is_refused(
    tmp_path, capsys, log_bytes, name, kind, argv, written, how
):
    folder = tmp_path / "out"
    folder.mkdir()
    if how == "same":  # the input itself is the file the command would write there
        inp = folder / written
        inp.write_bytes(_contents(kind, log_bytes))
    else:
        inp = tmp_path / "input.toml"
        inp.write_bytes(_contents(kind, log_bytes))
        if how == "symlink":
            (folder / written).symlink_to(inp)
        else:
            os.link(inp, folder / written)
    before = sha(inp)
    rc, err = run([{"IN": inp, "DIR": folder}.get(a, a) for a in argv], capsys)
    one_line(rc, err, f"--out {str(folder)!r}: its {written} is the input {str(inp)!r}")
    assert sha(inp) == before
    assert sorted(p.name for p in folder.iterdir()) == [written]  # nothing else written either


def test_check_output_path_compares_files_not_names(tmp_path):
    a = tmp_path / "a.npz"
    a.write_bytes(b"log")
    os.link(a, tmp_path / "b.npz")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.npz").symlink_to(a)
    for out in (a, tmp_path / "b.npz", tmp_path / "sub" / "c.npz", tmp_path / "sub" / ".." / "a.npz"):
        with pytest.raises(ValueError, match=r"^--export .* is the input .*a\.npz"):
            check_output_path(out, inputs=[a], option="--export")
    # another file, or an input that does not exist, is no objection
    assert check_output_path(tmp_path / "new.html", inputs=[a, tmp_path / "missing", None]) == tmp_path / "new.html"
    with pytest.raises(ValueError, match=r"^--out: empty path$"):
        check_output_path("", inputs=[a])
    with pytest.raises(ValueError, match=r"^--out: empty path$"):
        check_output_folder("", ["log.npz"])


def test_view_and_render_write_nothing_beside_their_input(tmp_path, capsys, log_bytes):
    """A read-only command writes only the output asked for: the log's folder is unchanged
    (every name and every file's bytes). (The report of issue 33 said `view --export` rewrote
    metrics.json beside the log; not reproduced, and held here.)"""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "log.npz").write_bytes(log_bytes)
    (run_dir / "metrics.json").write_text('{"mine": 1}')
    snapshot = {p.name: sha(p) for p in run_dir.iterdir()}
    rc, err = run(["view", run_dir / "log.npz", "--export", tmp_path / "page.html", "--max-frames", "2"], capsys)
    assert rc == 0, err
    assert {p.name: sha(p) for p in run_dir.iterdir()} == snapshot
    assert (tmp_path / "page.html").stat().st_size > 0


# ---- item 2: what is at the path ---------------------------------------------------------------
def _make_node(path: Path, kind: str):
    """A fifo, a socket or a character device (the numbers of /dev/null) at ``path``; returns
    what keeps it open (the socket), or skips when this process may not make one."""
    if kind == "fifo":
        os.mkfifo(path)
        return None
    if kind == "socket":
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(path.name)  # relative: the test runs in its folder (a socket path has at most 107 bytes)
        return s
    if os.geteuid() != 0:
        pytest.skip("making a device node (os.mknod) needs root")
    try:
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("this container does not allow os.mknod even as root")
    return None


KIND_TEXT = {"fifo": "is a fifo (named pipe), not a regular file", "socket": "is a socket, not a regular file"}
KIND_TEXT["device"] = "is a character device, not a regular file"
IS_KIND = {"fifo": stat.S_ISFIFO, "socket": stat.S_ISSOCK, "device": stat.S_ISCHR}
NODE_CASES = [
    ("view", ["view", "LOG", "--export", "OUT"], "--export", "page.html"),
    ("render", ["render", "LOG", "--out", "OUT", "--no-progress"], "--out", "video.gif"),
    ("identify", ["identify", "LOG", "--out", "OUT"], "--out", "p.toml"),
    ("model", ["model", "--out", "OUT"], "--out", "m.xml"),
]


@pytest.mark.parametrize("kind", ["fifo", "socket", "device"])
@pytest.mark.parametrize("name, argv, option, out_name", NODE_CASES, ids=[c[0] for c in NODE_CASES])
def test_a_fifo_socket_or_device_at_the_output_is_refused(
    tmp_path, capsys, monkeypatch, log_bytes, name, argv, option, out_name, kind
):
    monkeypatch.chdir(tmp_path)
    Path("log.npz").write_bytes(log_bytes)
    out = tmp_path / out_name
    keep = _make_node(out, kind)
    try:
        rc, err = run([{"LOG": "log.npz", "OUT": out_name}.get(a, a) for a in argv], capsys)
        one_line(rc, err, f"{option} {out_name!r} {KIND_TEXT[kind]}")
        assert IS_KIND[kind](os.lstat(out).st_mode)  # still what it was
    finally:
        if keep is not None:
            keep.close()


def test_a_fifo_in_an_output_folder_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "hold.toml").write_text(HOLD)
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "log.csv")
    rc, err = run(["simulate", tmp_path / "hold.toml", "--out", folder, "--no-progress"], capsys)
    one_line(rc, err, f"--out {str(folder)!r}: its log.csv is a fifo (named pipe), not a regular file")
    assert stat.S_ISFIFO(os.lstat(folder / "log.csv").st_mode) and not (folder / "log.npz").exists()


def test_the_atomic_writers_refuse_what_is_not_a_regular_file(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ValueError, match=r"fifo' is a fifo \(named pipe\), not a regular file"):
        atomic_write_text(tmp_path / "fifo", "x")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode)
    (tmp_path / "to_fifo").symlink_to("fifo")
    with pytest.raises(ValueError, match=r"is a symbolic link to .*fifo', which is a fifo"):
        atomic_write_text(tmp_path / "to_fifo", "x")
    (tmp_path / "d").mkdir()
    with pytest.raises(ValueError, match=r"is a folder; give a file name"):
        atomic_write_text(tmp_path / "d", "x")
    (tmp_path / "loop1").symlink_to("loop2")
    (tmp_path / "loop2").symlink_to("loop1")
    with pytest.raises(ValueError, match=r"symbolic link that never ends \(a loop\)"):
        atomic_write_text(tmp_path / "loop1", "x")
    (tmp_path / "nowhere").symlink_to("no_folder/x.txt")
    with pytest.raises(ValueError, match=r"which is in a folder that does not exist"):
        atomic_write_text(tmp_path / "nowhere", "x")
    assert not (tmp_path / "no_folder").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "fifo", "loop1", "loop2", "nowhere", "to_fifo"]


def test_a_symbolic_link_is_written_through(tmp_path):
    target = tmp_path / "data" / "real.txt"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(Path("data") / "real.txt")
    assert output_target(link) == target.resolve()
    atomic_write_text(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(Path("data") / "real.txt")
    assert target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["real.txt"]  # no temporary left
    # a dangling link creates its target (its folder exists)
    dangling = tmp_path / "dangling.txt"
    dangling.symlink_to(Path("data") / "made.txt")
    atomic_write_text(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "data" / "made.txt").read_text() == "made"
    # a hard link is another name of the file: the path gets the new file, the other keeps the old
    os.link(target, tmp_path / "hard.txt")
    atomic_write_text(tmp_path / "hard.txt", "newer")
    assert (tmp_path / "hard.txt").read_text() == "newer" and target.read_text() == "new"


def test_the_commands_write_through_a_symbolic_link(tmp_path, capsys, log_bytes):
    (tmp_path / "real.xml").write_text("old")
    (tmp_path / "model.xml").symlink_to("real.xml")
    rc, err = run(["model", "--out", tmp_path / "model.xml"], capsys)
    assert rc == 0, err
    assert (tmp_path / "model.xml").is_symlink() and (tmp_path / "real.xml").read_text().startswith("<mujoco")
    (tmp_path / "log.npz").write_bytes(log_bytes)
    (tmp_path / "page.html").symlink_to("pages/real.html")  # dangling: its target is made
    (tmp_path / "pages").mkdir()
    rc, err = run(["view", tmp_path / "log.npz", "--export", tmp_path / "page.html", "--max-frames", "2"], capsys)
    assert rc == 0, err
    assert (tmp_path / "page.html").is_symlink()
    assert 'id="scara-viewer"' in (tmp_path / "pages" / "real.html").read_text()


# ---- items 6 and 10: an empty --export, --host ::1, options checked before the run --------------
def _serve_once(monkeypatch):
    """Instead of waiting for Ctrl-C: fetch the page once, then stop (what was fetched is kept)."""
    served = {}

    def fake(server):
        with urllib.request.urlopen(server.url, timeout=10) as r:
            served["status"], served["url"] = r.status, server.url
        server.stop()

    monkeypatch.setattr(cli.simulate, "serve_until_interrupted", fake)
    return served


def test_an_empty_export_path_is_refused_not_served(tmp_path, capsys, monkeypatch, log_bytes):
    served = _serve_once(monkeypatch)
    (tmp_path / "log.npz").write_bytes(log_bytes)
    rc, err = run(["view", tmp_path / "log.npz", "--export", "", "--port", "0"], capsys)
    one_line(rc, err, "scara-mj view: error: --export: empty path")
    assert served == {}


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _ipv6_loopback(), reason="this machine has no IPv6 loopback to serve on")
def test_view_serves_on_an_ipv6_address(tmp_path, capsys, monkeypatch, log_bytes):
    served = _serve_once(monkeypatch)
    (tmp_path / "log.npz").write_bytes(log_bytes)
    rc, err = run(["view", tmp_path / "log.npz", "--host", "::1", "--port", "0", "--max-frames", "2"], capsys)
    assert rc == 0, err
    assert served["status"] == 200 and served["url"].startswith("http://[::1]:")


@pytest.mark.parametrize(
    "option, value, text",
    [
        ("--port", "99999", "--port = 99999: an integer in [0, 65535]"),
        ("--max-frames", "1", "--max-frames = 1: an integer in [2, 10000]"),
        ("--view-fps", "0", "--view-fps = 0.0: must lie in (0, 1000]"),
    ],
)
def test_simulate_view_checks_its_options_before_the_run(tmp_path, capsys, option, value, text):
    (tmp_path / "hold.toml").write_text(HOLD)
    out = tmp_path / "out"
    rc, err = run(["simulate", tmp_path / "hold.toml", "--out", out, "--view", option, value, "--no-progress"], capsys)
    one_line(rc, err, text)
    assert not out.exists()  # refused before the run: no log was written
