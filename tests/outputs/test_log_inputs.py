"""Every reader of a log (``view``, ``render``, ``identify``) checks it the same way, and the
viewer shows all of it, readably (issue 33, items 6, 7, 11 and 19).

Truths: the log itself (its row count and time span against the page's frames; the array and
the shape that are wrong, in an exact message, the same from every command), the pixels of a
real headless Chromium (where each text of the page is drawn: inside the page, none over
another), the file's bytes (the page's size against a bound; the GIF's frame size against
``--size``, read back with imageio).
"""

from __future__ import annotations

import copy
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.scenarios import scenario_path
from scara_mj.sim.errors import SimulationError
from scara_mj.sim.scenario import load_scenario, run

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"  # tests/artifacts (ignored by git)


@pytest.fixture(scope="module")
def path_log():
    """2.5 s of the paper's path on the analytic plant: 2500 rows at 1 kHz."""
    return run(load_scenario(scenario_path("paper_path")).with_sim(physics="analytic"))


@pytest.fixture(scope="module")
def path_file(path_log, tmp_path_factory):
    p = tmp_path_factory.mktemp("logs") / "log.npz"
    path_log.save_npz(p)
    return p


def _errors(capsys, argv) -> tuple[int, str]:
    code = cli.main([str(a) for a in argv])
    return code, capsys.readouterr().err.strip()


def _commands(log: Path, tmp: Path) -> dict[str, list]:
    """Each command that reads a log, on ``log``."""
    return {
        "view": ["view", log, "--export", tmp / "page.html"],
        "render": ["render", log, "--out", tmp / "v.gif", "--no-progress"],
        "identify": ["identify", log, "--out", tmp / "p.toml"],
    }


def _one_line_from_each(capsys, log: Path, tmp: Path, names=("view", "render", "identify")) -> set[str]:
    """The error each command gives on ``log``, without its ``scara-mj NAME: error:`` prefix."""
    found = set()
    for name, argv in _commands(log, tmp).items():
        if name not in names:
            continue
        code, err = _errors(capsys, argv)
        assert code == 2 and "\n" not in err and "Traceback" not in err, (name, err)
        prefix = f"scara-mj {name}: error: "
        assert err.startswith(prefix), err
        found.add(err[len(prefix) :])
    return found


def _archive(path_file: Path, tmp: Path, **change) -> Path:
    z = dict(np.load(path_file))
    z.update(change)
    out = tmp / "changed.npz"
    np.savez(out, **z)
    return out


# ---- item 7: one validator of a log file, naming the array and the shape --------------------
@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("q", lambda z: z["q"][:, :2], "array 'q' has shape (2500, 2); expected (2500, 3) "
         "(a row for each of the 2500 times in t, 3 columns: theta1, theta2, d3)"),
        ("tau", lambda z: z["tau"][:-1], "array 'tau' has shape (2499, 3); expected (2500, 3) "
         "(a row for each of the 2500 times in t, 3 columns: theta1, theta2, d3)"),
        ("tau", lambda z: z["tau"].astype(str), "array 'tau' holds <U32 values; expected numbers, shape (2500, 3)"),
    ],
)  # fmt: skip
def test_an_array_of_the_wrong_shape_or_kind_is_named_with_the_shape_expected(
    path_file, tmp_path, capsys, key, value, expected
):
    bad = _archive(path_file, tmp_path, **{key: value(dict(np.load(path_file)))})
    assert _one_line_from_each(capsys, bad, tmp_path) == {f"log {str(bad)!r}: {expected}"}
    assert not (tmp_path / "page.html").exists() and not (tmp_path / "p.toml").exists()


def test_the_other_arrays_of_a_scara_mj_log_are_checked_by_view_and_render(path_file, tmp_path, capsys):
    # identify reads t, q and tau only (a robot's own log has no tool); view and render read all
    bad = _archive(path_file, tmp_path, tool=np.zeros((2500, 2)))
    want = (
        f"log {str(bad)!r}: array 'tool' has shape (2500, 2); expected (2500, 3) "
        "(a row for each of the 2500 times in t, 3 columns: x, y, z in m)"
    )
    assert _one_line_from_each(capsys, bad, tmp_path, ("view", "render")) == {want}


def test_an_archive_holding_python_objects_says_which_array(path_file, tmp_path, capsys):
    bad = _archive(path_file, tmp_path, x=np.array([1, "a", None], dtype=object))
    for name, argv in _commands(bad, tmp_path).items():
        code, err = _errors(capsys, argv)
        what = "a log with arrays t, q and tau" if name == "identify" else "a scara-mj log (saved by SimLog.save_npz)"
        assert code == 2 and err == (
            f"scara-mj {name}: error: log {str(bad)!r}: array 'x' holds Python objects (dtype object); "
            f"{what} holds only numeric arrays (objects are never unpickled: that can run code)"
        ), err


# ---- item 6: one check of the time axis, the same for every command --------------------------
def test_a_time_axis_that_runs_backwards_is_refused_by_every_reader_alike(path_file, tmp_path, capsys):
    t = np.load(path_file)["t"]
    bad = _archive(path_file, tmp_path, t=t[::-1].copy())
    assert _one_line_from_each(capsys, bad, tmp_path) == {
        f"log {str(bad)!r}: t[1] = 2.498 s is not after t[0] = 2.499 s: the time axis must increase strictly"
    }


def test_an_unevenly_sampled_time_axis_is_refused_by_every_reader_alike(path_file, tmp_path, capsys):
    t = np.load(path_file)["t"].copy()
    t[1000:] += 0.0005
    bad = _archive(path_file, tmp_path, t=t)
    (msg,) = _one_line_from_each(capsys, bad, tmp_path)
    assert msg.startswith(f"log {str(bad)!r}: t is not evenly sampled: the step from row 999 to 1000 is 0.0015 s")
    assert "constant rate" in msg


def test_a_non_finite_time_is_refused_by_every_reader_alike(path_file, tmp_path, capsys):
    t = np.load(path_file)["t"].copy()
    t[7] = np.inf
    bad = _archive(path_file, tmp_path, t=t)
    assert _one_line_from_each(capsys, bad, tmp_path) == {
        f"log {str(bad)!r}: t[7] = inf: the time axis must be finite (1 of 2500 rows are not)"
    }


# ---- item 6: non-finite rows are shown, and said, never cut off ------------------------------
def _values(spec) -> np.ndarray:
    """The numbers of a figure's array (plotly writes a NumPy array as a base64 typed array)."""
    import base64

    if isinstance(spec, dict):
        return np.frombuffer(base64.b64decode(spec["bdata"]), dtype=np.dtype(spec["dtype"])).astype(float)
    return np.asarray(spec, float)


def test_the_viewer_shows_the_whole_run_of_a_log_with_non_finite_rows_and_says_where(path_log, tmp_path, capsys):
    from scara_mj.outputs.viewer import viewer_figure

    log = copy.deepcopy(path_log)
    log.q[100:200] = np.nan
    log.q[1500, 2] = np.inf
    fig = viewer_figure(log)
    meta = fig["layout"]["meta"]
    assert meta["frame_rows"][0] == 0 and meta["frame_rows"][-1] == len(log.t) - 1 == 2499
    assert meta["frame_times"][0] == log.t[0] and meta["frame_times"][-1] == log.t[-1]
    assert meta["nonfinite_rows"] == 101
    note = (
        "non-finite values (q) in 101 of 2500 rows: 100-199 (t = 0.1000-0.1990 s), 1500 (t = 1.5000 s): "
        "shown as gaps in the plots, the scene holding the last finite pose"
    )
    texts = [a["text"].replace("<br>", " ") for a in fig["layout"]["annotations"]]
    assert texts.count(note) == 1
    # every gap is drawn, however short: the plotted d3 line is not finite at rows 100 and 1500
    d3 = next(d for d in fig["data"] if d.get("name") == "d3 [m]")
    x, y = _values(d3["x"]), _values(d3["y"])
    assert not np.isfinite(y[np.isclose(x, 1.5)]).any() and not np.isfinite(y[np.isclose(x, 0.1)]).any()
    assert np.isfinite(y[x < 0.1]).all() and np.isfinite(y[(x > 0.2) & (x < 1.49)]).all()
    # the command says it on stderr, and writes the page
    p = tmp_path / "nan.npz"
    log.save_npz(p)
    code = cli.main(["view", str(p), "--export", str(tmp_path / "nan.html")])
    cap = capsys.readouterr()
    assert code == 0 and cap.err.strip() == f"scara-mj view: note: {note}"
    assert note in (tmp_path / "nan.html").read_text().replace("<br>", " ")


# ---- item 19: render --size of a GIF is the GIF's size ---------------------------------------
def test_render_to_a_gif_writes_the_size_asked_for(tmp_path, capsys):
    import imageio.v3 as iio

    log = run(load_scenario(scenario_path("paper_fixed_point")).with_sim(physics="analytic"), duration=0.5)
    log.save_npz(tmp_path / "log.npz")
    gif = tmp_path / "v.gif"
    code = cli.main(["render", str(tmp_path / "log.npz"), "--out", str(gif), "--size", "320x240", "--no-progress"])
    out = capsys.readouterr().out
    frames = iio.imread(gif)
    assert code == 0 and frames.shape[1:3] == (240, 320), frames.shape
    assert "frames 320x240 at" in out


# ---- item 11: the page of a time-optimal run and of a failed run, read in a browser ----------
pytest.importorskip("plotly")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def time_optimal_log():
    return run(load_scenario(scenario_path("pick_and_place_time_optimal")))


FLAKY = """
import numpy as np
from scara_mj.control import Controller

class Flaky(Controller):
    def __call__(self, t, q, qd, ref):
        if t > 0.6:
            raise np.linalg.LinAlgError(
                "Singular matrix: the gain schedule's Riccati solve did not converge after 50 iterations"
            )
        return self.model.G(q) + 400.0 * (ref.q - q) + 40.0 * (ref.qd - qd)
"""


@pytest.fixture(scope="module")
def failed_log(tmp_path_factory):
    """The partial log of a run a plug-in stopped, with a long reason."""
    d = tmp_path_factory.mktemp("flaky")
    (d / "flaky_viewer_ctrl.py").write_text(FLAKY)
    (d / "flaky.toml").write_text(
        'name = "flaky_pick_and_place_with_a_long_name"\n[controller]\nname = "flaky_viewer_ctrl:Flaky"\n'
        '[trajectory]\ntype = "quintic"\nq0 = [0.0, 0.0, 0.05]\nqf = [0.5, 0.5, 0.08]\nduration = 1.0\n'
        '[sim]\nduration = 1.0\nphysics = "analytic"\n'
    )
    sys.path.insert(0, str(d))
    try:
        with pytest.raises(SimulationError) as e:
            run(load_scenario(d / "flaky.toml"))
    finally:
        sys.path.remove(str(d))
        sys.modules.pop("flaky_viewer_ctrl", None)
    assert "Riccati solve did not converge" in e.value.log.meta["failed"]
    return e.value.log


def test_the_exported_page_of_a_time_optimal_run_is_smaller_than_stated(time_optimal_log, tmp_path, capsys):
    import plotly.offline

    p = tmp_path / "log.npz"
    time_optimal_log.save_npz(p)
    page = tmp_path / "to.html"
    assert cli.main(["view", str(p), "--export", str(page)]) == 0
    size = page.stat().st_size
    # the bound docs/guide/viewer.md states: under 9 MB, of which 4.8 MB are plotly.js itself
    assert size < 9.0e6 and size - len(plotly.offline.get_plotlyjs()) < 4.0e6, size
    line = capsys.readouterr().out.strip()
    mb = float(re.search(r"\(([\d.]+) MB, one self-contained page", line).group(1))
    assert abs(mb - size / 1e6) <= 0.05, (line, size)


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    if CHROMIUM is None:
        pytest.skip("no chromium binary (apt-get install chromium)")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(
            executable_path=CHROMIUM, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
        )
        yield b
        b.close()


JS_BOXES = """Array.from(document.querySelectorAll(
    '#scara-viewer g.annotation, #scara-viewer .gtitle, #scara-viewer g.y4tick')).map(g => {
    const r = g.getBoundingClientRect();
    return {kind: g.getAttribute('class'), text: g.textContent, l: r.left, r: r.right, t: r.top, b: r.bottom};
})"""
JS_FRAMES = "document.querySelector('#scara-viewer')._transitionData._frames"


def _page_boxes(browser, html: Path, shot: str, frame: int | None = None):
    """Where each text of the page is drawn (px) and the annotations' texts, after a jump to
    ``frame``; a screenshot kept."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    ctx.set_offline(True)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(html.resolve().as_uri())
    page.wait_for_function(
        "document.querySelector('#scara-viewer') && document.querySelector('#scara-viewer')._fullLayout",
        timeout=90000,
    )
    page.wait_for_timeout(500)
    if frame is not None:
        name = page.evaluate(f"{JS_FRAMES}[{frame}].name")
        page.evaluate(
            "(n) => Plotly.animate('scara-viewer', [n], {mode: 'immediate', frame: {duration: 0, redraw: true},"
            " transition: {duration: 0}})",
            name,
        )
        page.wait_for_timeout(1200)
    boxes = [b for b in page.evaluate(JS_BOXES) if b["r"] > b["l"] and b["b"] > b["t"]]
    texts = page.evaluate(
        "Array.from(document.querySelector('#scara-viewer')._fullLayout.annotations).map(a => a.text)"
    )
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / shot))
    ctx.close()
    assert errors == []
    return boxes, texts


def _inside_and_apart(boxes, width: int = 1280):
    for b in boxes:
        assert b["l"] >= 0 and b["r"] <= width, f"{b['text'][:60]!r} is drawn at x {b['l']:.0f}-{b['r']:.0f} px"
    texts = [b for b in boxes if "tick" not in (b["kind"] or "")]
    for i, a in enumerate(texts):
        for b in texts[i + 1 :]:
            apart = a["r"] <= b["l"] or b["r"] <= a["l"] or a["b"] <= b["t"] or b["b"] <= a["t"]
            assert apart, f"{a['text'][:50]!r} and {b['text'][:50]!r} are drawn over each other"


def test_the_time_optimal_page_names_every_limit_inside_the_page(time_optimal_log, browser, tmp_path):
    from scara_mj.outputs.viewer import cursor_text, export_html, viewer_figure

    log = time_optimal_log
    html = export_html(log, tmp_path / "to.html")
    rows = viewer_figure(log)["layout"]["meta"]["frame_rows"]
    j = len(rows) // 3
    boxes, texts = _page_boxes(browser, html, "log_inputs_time_optimal.png", frame=j)
    _inside_and_apart(boxes)
    # the active-limit axis names each limit the run reaches (by the log's own codes)
    names = ["none", *log.meta["limit_names"]]
    reached = [names[int(c)] for c in np.unique(log.diagnostics["active_limit"])]
    assert [b["text"] for b in boxes if b["kind"] and "y4tick" in b["kind"]] == reached
    # after the jump the readout is the log's row, the subplots' titles and the run's title unchanged
    assert cursor_text(log, rows[j]) in texts and f"limit: {names[int(log.diagnostics['active_limit'][rows[j]])]}" in (
        cursor_text(log, rows[j])
    )
    assert {"joint positions", "force / limit", "saturation", "active limit"} <= set(texts)
    assert "pick_and_place_time_optimal: sdre, mujoco plant" in texts
    # a row whose code is not reported reads as such, and the page is still made
    unknown = copy.deepcopy(log)
    unknown.diagnostics["active_limit"] = log.diagnostics["active_limit"].astype(float)
    unknown.diagnostics["active_limit"][rows[j]] = np.nan
    assert cursor_text(unknown, rows[j]).endswith("   limit: nan") and viewer_figure(unknown, max_frames=20)


def test_a_failed_runs_long_title_stays_clear_of_the_readout(failed_log, browser, tmp_path):
    from scara_mj.outputs.viewer import export_html

    html = export_html(failed_log, tmp_path / "failed.html")
    boxes, texts = _page_boxes(browser, html, "log_inputs_failed_run.png")
    _inside_and_apart(boxes)
    title = [t.replace("<br>", " ") for t in texts if "stopped:" in t]
    assert title == [
        "flaky_pick_and_place_with_a_long_name: Flaky, analytic plant stopped: " + failed_log.meta["failed"]
    ]


def test_an_in_memory_log_is_checked_as_a_file_is(path_log):
    from scara_mj.outputs.viewer import viewer_figure

    log = copy.deepcopy(path_log)
    log.tool = log.tool[:, :2]
    with pytest.raises(ValueError, match=re.escape("log: array 'tool' has shape (2500, 2); expected (2500, 3)")):
        viewer_figure(log)
    assert path_log.check() == 2500
