"""The browser replay, driven in a real headless Chromium (Debian's package, which .ci/run
installs), through Playwright pointed at that binary.

Truths: the log itself (the cursor's values at a frame are the log's at that frame's row),
the page's own console (no error), the pixels (the 3D canvas is not blank; moving the
timeline moves the arm), the network off (the exported page needs none), the socket (the
server listens on loopback only and is gone after stop). Screenshots at two times are kept
in tests/artifacts/.
"""

from __future__ import annotations

import shutil
import socket
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, run

pytest.importorskip("plotly")
sync_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary (apt-get install chromium)")
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"  # tests/artifacts (ignored by git)

from scara_mj.outputs.viewer import ViewerServer, cursor_text, export_html, viewer_html  # noqa: E402

JS_FRAMES = "document.querySelector('#scara-viewer')._transitionData._frames"


@pytest.fixture(scope="module")
def logs():
    pp = run(load_scenario(scenario_path("pick_and_place")))
    to = run(load_scenario(scenario_path("paper_path")).with_sim(physics="analytic"))
    return {"pick_and_place": pp, "analytic": to}


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(
            executable_path=CHROMIUM,
            args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"],
        )
        yield b
        b.close()


def _open(browser, url: str, offline: bool):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    if offline:
        ctx.set_offline(True)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    ready = "document.querySelector('#scara-viewer') && document.querySelector('#scara-viewer')._fullLayout"
    page.wait_for_function(ready, timeout=90000)
    page.wait_for_timeout(500)
    return ctx, page, errors


def _scene(page) -> np.ndarray:
    """The 3D scene's pixels (the left part of the page)."""
    from io import BytesIO

    from PIL import Image

    png = page.screenshot(clip={"x": 250, "y": 150, "width": 480, "height": 520})
    return np.asarray(Image.open(BytesIO(png)).convert("RGB"), float)


def _go_to_frame(page, j: int) -> str:
    name = page.evaluate(f"{JS_FRAMES}[{j}].name")
    page.evaluate(
        "(n) => Plotly.animate('scara-viewer', [n], {mode: 'immediate', frame: {duration: 0, redraw: true},"
        " transition: {duration: 0}})",
        name,
    )
    page.wait_for_timeout(1200)
    texts = page.evaluate(
        "Array.from(document.querySelector('#scara-viewer')._fullLayout.annotations).map(a => a.text)"
        ".filter(t => t.startsWith('t = '))"
    )
    assert len(texts) == 1, texts
    return texts[0]


@pytest.mark.parametrize("which", ["pick_and_place", "analytic"])
def test_the_exported_page_replays_offline_from_a_file_url(logs, browser, tmp_path, which):
    log = logs[which]
    page_path = export_html(log, tmp_path / "run.html")
    assert "cdn.plot.ly" not in page_path.read_text()[:2000]  # plotly.js is in the page itself
    ctx, page, errors = _open(browser, page_path.resolve().as_uri(), offline=True)
    try:
        rows = page.evaluate("document.querySelector('#scara-viewer').layout.meta.frame_rows")
        first = _scene(page)
        assert first.std() > 5.0  # not blank: the arm, the table
        j = len(rows) // 2
        text = _go_to_frame(page, j)
        assert text == cursor_text(log, rows[j])  # the cursor shows the log's values at that row
        later = _scene(page)
        assert np.abs(later - first).mean() > 0.2  # the arm moved in the picture
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / f"viewer_{which}_t{log.t[rows[j]]:.3f}.png"))
        _go_to_frame(page, 0)
        page.screenshot(path=str(ARTIFACTS / f"viewer_{which}_t0.png"))
        assert errors == []
    finally:
        ctx.close()


def test_the_server_listens_on_loopback_only_and_stops_cleanly(logs, browser):
    log = logs["analytic"]
    server = ViewerServer(viewer_html(log, max_frames=20), port=0)
    try:
        assert server.host == "127.0.0.1" and server.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(server.url, timeout=10) as r:
            assert r.status == 200 and b"scara-viewer" in r.read()
        ctx, page, errors = _open(browser, server.url, offline=False)
        assert errors == [] and _scene(page).std() > 5.0
        ctx.close()
        # not reachable on the machine's other addresses
        others = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)} - {"127.0.0.1"}
        for addr in others:
            with pytest.raises(OSError):
                socket.create_connection((addr, server.port), timeout=2).close()
    finally:
        server.stop()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", server.port), timeout=2).close()
    assert not server._thread.is_alive()
    with pytest.raises(ValueError, match=r"port = 99999: an integer in \[0, 65535\]"):
        ViewerServer("<html></html>", port=99999)
    with ViewerServer("<html></html>", port=0) as busy, pytest.raises(ValueError, match="cannot serve on host"):
        ViewerServer("<html></html>", port=busy.port)


def test_a_failed_runs_partial_log_replays_all_its_rows_and_names_the_non_finite_ones(logs, tmp_path):
    log = logs["analytic"]
    import copy

    part = copy.deepcopy(log)
    cut = len(part.t) // 3
    part.q[cut:] = np.nan
    part.meta["failed"] = "plant state became non-finite (test)"
    html = viewer_html(part, max_frames=50)
    assert "stopped: plant state became non-finite" in html
    from scara_mj.outputs.viewer import nonfinite_note, viewer_figure

    meta = viewer_figure(part, max_frames=50)["layout"]["meta"]
    assert max(meta["frame_rows"]) == len(part.t) - 1  # the whole log, not cut at its first NaN
    assert meta["nonfinite_rows"] == len(part.t) - cut
    assert f"in {len(part.t) - cut} of {len(part.t)} rows: {cut}-{len(part.t) - 1}" in nonfinite_note(part)


def test_the_command_exports_and_refuses_bad_options(logs, tmp_path, capsys):
    log = logs["analytic"]
    log.save_npz(tmp_path / "log.npz")
    log_path = str(tmp_path / "log.npz")
    assert cli.main(["view", log_path, "--export", str(tmp_path / "p.html"), "--max-frames", "30"]) == 0
    assert "self-contained" in capsys.readouterr().out and (tmp_path / "p.html").stat().st_size > 1e6
    assert cli.main(["view", log_path, "--export", str(tmp_path / "q.html"), "--max-frames", "1"]) != 0
    assert "--max-frames = 1: an integer in [2, 10000]" in capsys.readouterr().err


def test_simulate_view_serves_the_run(monkeypatch, tmp_path, capsys):
    served = {}

    def fake_serve(server):  # instead of waiting for Ctrl-C: fetch the page, then stop
        with urllib.request.urlopen(server.url, timeout=10) as r:
            served["status"] = r.status
        server.stop()

    monkeypatch.setattr(cli.simulate, "serve_until_interrupted", fake_serve)
    code = cli.main(
        ["simulate", "paper_fixed_point", "--out", str(tmp_path / "run"), "--view", "--port", "0", "--no-progress"]
    )
    assert code == 0 and served["status"] == 200
    assert "loopback only" in capsys.readouterr().out
