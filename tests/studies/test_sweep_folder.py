"""A sweep's folder belongs to one sweep (issue 33, item 3): a run of another sweep into it is
refused, naming both, instead of "resuming" it with the other sweep's rows; what only
schedules the samples (workers, batch, threads, the sweep's name) is not another sweep; the
counts printed are those of this sweep's samples; and a folder written before sweep.json
existed is adopted only when asked and only if its rows are this sweep's samples."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from scara_mj.apps import cli
from scara_mj.scenarios import scenario_path
from scara_mj.studies.sweep import run_sweep, sweep_from_dict

BIG = {
    "name": "big",
    "scenario": "paper_path",
    "mode": "random",
    "samples": 4,
    "seed": 5,
    "duration": 2.0,
    "parameters": {"payload_mass": {"low": 0.0, "high": 0.1}, "delay_steps": {"values": [0, 1]}},
}


def _toml(d: dict) -> str:
    """A sweep file's text for the flat dict ``d`` (the shape of BIG)."""
    lines = []
    for k, v in d.items():
        if k != "parameters":
            lines.append(f"{k} = {json.dumps(v)}")
    lines.append("[parameters]")
    for k, v in d["parameters"].items():
        lines.append(f"{k} = {{ {', '.join(f'{a} = {json.dumps(b)}' for a, b in v.items())} }}")
    return "\n".join(lines) + "\n"


def _write_sweep(folder, name, **changes):
    d = {**BIG, "name": name, **changes}
    path = folder / f"{name}.toml"
    path.write_text(_toml(d))
    return path


@pytest.fixture(scope="module")
def big_folder(tmp_path_factory):
    """The folder of BIG, run once (4 samples); tests work on copies."""
    out = tmp_path_factory.mktemp("big") / "sw"
    s = run_sweep(sweep_from_dict(BIG, source="big.toml"), out, workers=1, progress=False)
    assert s["ok"] == 4
    return out


@pytest.fixture
def folder(big_folder, tmp_path):
    out = tmp_path / "sw"
    shutil.copytree(big_folder, out)
    return out


def _snapshot(out):
    return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}


def _one_line_error(capsys, code):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_a_sweep_into_another_sweeps_folder_is_refused_naming_both(folder, tmp_path, capsys):
    """The issue's case: a smaller sweep run into a bigger one's --out read "8 samples (0 run
    now, 8 resumed), 200 ok" and wrote the other sweep's rows as its table."""
    small = _write_sweep(tmp_path, "small", samples=2)
    before = _snapshot(folder)
    line = _one_line_error(capsys, cli.main(["sweep", str(small), "--out", str(folder), "--no-progress"]))
    assert "belongs to another sweep" in line
    assert "sweep 'big' (big.toml" in line and f"sweep 'small' ({small}" in line, line
    assert "samples (4 vs 2)" in line, line
    assert _snapshot(folder) == before  # results, table, summary, manifest: byte for byte


@pytest.mark.parametrize(
    "changes, differs",
    [
        ({"seed": 6}, "seed (5 vs 6)"),
        ({"duration": 2.5}, "duration (2.0 vs 2.5)"),
        ({"success_error": 2e-3}, "success_error (0.001 vs 0.002)"),
        ({"parameters": {**BIG["parameters"], "delay_steps": {"values": [0, 2]}}}, "parameters (delay_steps)"),
        (
            {"mode": "grid", "samples": None, "parameters": {"delay_steps": {"values": [0, 1, 2, 3]}}},
            "mode ('random' vs 'grid')",
        ),
    ],
)
def test_each_setting_that_changes_the_rows_is_another_sweep(folder, changes, differs):
    before = _snapshot(folder)
    spec = sweep_from_dict({k: v for k, v in {**BIG, **changes}.items() if v is not None}, source="other.toml")
    with pytest.raises(ValueError, match="belongs to another sweep") as e:
        run_sweep(spec, folder, workers=1, progress=False)
    assert differs in str(e.value), str(e.value)
    assert _snapshot(folder) == before


def test_the_scenarios_content_is_part_of_the_sweep(folder, tmp_path):
    """A copy of the scenario elsewhere, or with a comment more, gives the same rows; a changed
    value does not."""
    text = scenario_path("paper_path").read_text()
    same = tmp_path / "same.toml"
    same.write_text("# a comment changes no row\n" + text)
    s = run_sweep(sweep_from_dict({**BIG, "scenario": str(same)}, source="copy.toml"), folder, progress=False)
    assert (s["ran_now"], s["resumed"], s["ok"]) == (0, 4, 4)
    changed = tmp_path / "changed.toml"
    assert "[sim]" in text
    changed.write_text(text.replace("[sim]", "[sim]\nseed = 12345", 1))
    before = _snapshot(folder)
    with pytest.raises(ValueError, match="the scenario's content"):
        run_sweep(sweep_from_dict({**BIG, "scenario": str(changed)}, source="x.toml"), folder, progress=False)
    assert _snapshot(folder) == before


def test_scheduling_and_the_name_are_not_another_sweep(folder, tmp_path, capsys):
    renamed = _write_sweep(tmp_path, "renamed")
    argv = ["sweep", str(renamed), "--out", str(folder), "--workers", "2", "--batch", "1", "--no-progress"]
    assert cli.main(argv) == 0
    assert "renamed: 4 samples (0 run now, 4 resumed), 4 ok, 0 failed" in capsys.readouterr().out


def test_the_counts_are_this_sweeps_samples(folder, capsys):
    """A row whose index is not one of the sweep's samples (a results.csv joined by hand) is
    not resumed, counted nor put in the table: the folder is refused, as --adopt refuses it."""
    results = folder / "results.csv"
    rows = list(csv.DictReader(results.open(newline="")))
    stray = {**rows[0], "index": "9"}
    with results.open("a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(rows[0])).writerow(stray)
    before = _snapshot(folder)
    with pytest.raises(ValueError, match=r"it has a row of sample 9, this sweep has 4 samples \(0 to 3\)"):
        run_sweep(sweep_from_dict(BIG, source="big.toml"), folder, workers=1, progress=False)
    assert _snapshot(folder) == before


def test_a_folder_without_a_manifest_is_adopted_only_when_asked(folder, tmp_path, capsys):
    """Rows from before sweep.json: refused; with --adopt, resumed once every row is one of
    this sweep's samples (index, seed, swept values), and the manifest is written."""
    (folder / "sweep.json").unlink(missing_ok=True)
    before = _snapshot(folder)
    this = _write_sweep(tmp_path, "big")
    line = _one_line_error(capsys, cli.main(["sweep", str(this), "--out", str(folder), "--no-progress"]))
    assert "holds 4 rows of a sweep but no sweep.json" in line and "--adopt" in line, line
    assert _snapshot(folder) == before

    # rows of another seed, or more samples than this sweep has: not adopted
    other_seed = _write_sweep(tmp_path, "seed6", seed=6)
    line = _one_line_error(
        capsys, cli.main(["sweep", str(other_seed), "--out", str(folder), "--adopt", "--no-progress"])
    )
    assert (
        "cannot adopt its rows as sweep 'seed6'" in line
        and "sample 0 has seed = '5000015' there, '6000018' in this sweep" in line
    ), line
    fewer = _write_sweep(tmp_path, "fewer", samples=2)
    line = _one_line_error(capsys, cli.main(["sweep", str(fewer), "--out", str(folder), "--adopt", "--no-progress"]))
    assert "it has a row of sample 2, this sweep has 2 samples (0 to 1)" in line, line
    assert _snapshot(folder) == before

    assert cli.main(["sweep", str(this), "--out", str(folder), "--adopt", "--no-progress"]) == 0
    assert "big: 4 samples (0 run now, 4 resumed), 4 ok" in capsys.readouterr().out
    manifest = json.loads((folder / "sweep.json").read_text())
    assert manifest["sweep"] == "big" and manifest["definition"]["seed"] == 5
    assert (folder / "results.csv").read_bytes() == before["results.csv"]


def test_a_shipped_sweep_is_named_by_its_name(tmp_path):
    from scara_mj.scenarios import SWEEP_DIR, resolve_sweep, shipped_sweeps

    assert {"payload_mismatch", "robustness_random"} <= set(shipped_sweeps())
    assert resolve_sweep("robustness_random") == SWEEP_DIR / "robustness_random.toml"
    assert resolve_sweep(tmp_path / "mine.toml") == tmp_path / "mine.toml"  # a path stays a path
    with pytest.raises(ValueError, match="sweep 'nope': no such file and no shipped sweep of that name; shipped: "):
        resolve_sweep("nope")


def _cut(text: str, n: int) -> str:
    """The first ``n`` columns of a CSV text (as ``cut -d, -f1-n``)."""
    return "".join(",".join(line.split(",")[:n]) + "\n" for line in text.splitlines())


@pytest.mark.parametrize("kind", ["other columns", "first five columns", "plain text"])
def test_a_results_csv_no_manifest_names_is_never_overwritten(folder, tmp_path, capsys, kind):
    """Issue 33 trial, item 1: a results.csv that is not a sweep's rows, in a folder without
    sweep.json, was overwritten ("4 run now, 0 resumed", exit 0); it is refused, and with
    --adopt its columns are (both leave every file's bytes as they were)."""
    (folder / "sweep.json").unlink()
    results = folder / "results.csv"
    content = {
        "other columns": "index,value\n0,5\n",
        "first five columns": _cut(results.read_text(), 5),
        "plain text": "my notes on the payload, not a sweep\n",
    }[kind]
    results.write_text(content)
    before = _snapshot(folder)
    this = _write_sweep(tmp_path, "big")
    line = _one_line_error(capsys, cli.main(["sweep", str(this), "--out", str(folder), "--no-progress"]))
    assert "holds a results.csv that is no sweep's rows but no sweep.json" in line and "--adopt" in line, line
    assert _snapshot(folder) == before
    line = _one_line_error(capsys, cli.main(["sweep", str(this), "--out", str(folder), "--adopt", "--no-progress"]))
    assert "cannot adopt its rows as sweep 'big'" in line and "its columns differ" in line, line
    assert _snapshot(folder) == before
    assert results.read_text() == content


def _edit_rows(results, edit):
    """Rewrite results.csv with ``edit(rows, header)`` applied (a hand-edited or copied file)."""
    rows = list(csv.DictReader(results.open(newline="")))
    header = list(rows[0])
    header = edit(rows, header) or header
    with results.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header)
        w.writeheader()
        w.writerows(rows)


def _other_sweeps_columns(rows, header):
    for r in rows:
        r["noise_std"] = "0.0"
    return [*header[:2], "noise_std", *header[2:]]


def _edited_payload(rows, header):
    rows[2]["payload_mass"] = "0.5"


def _edited_seed(rows, header):
    rows[1]["seed"] = "7"


@pytest.mark.parametrize(
    "edit, names",
    [
        (_other_sweeps_columns, "its columns differ (extra ['noise_std'], missing [])"),
        (_edited_payload, "sample 2 has payload_mass = '0.5' there, "),
        (_edited_seed, "sample 1 has seed = '7' there, '5000016' in this sweep"),
    ],
)
def test_a_resume_checks_every_row_against_the_sweeps_samples(folder, capsys, edit, names):
    """Issue 33 trial, item 2: with sweep.json present the rows were never checked: another
    sweep's results.csv copied in was resumed as this sweep's (its success rate, its samples
    in table.csv, results.csv rewritten to this sweep's columns), and so was a hand-edited
    row. Each is refused in one line naming the first row that differs; nothing is written."""
    _edit_rows(folder / "results.csv", edit)
    before = _snapshot(folder)
    this = folder.parent / "big.toml"
    this.write_text(_toml(BIG))
    line = _one_line_error(capsys, cli.main(["sweep", str(this), "--out", str(folder), "--no-progress"]))
    assert f"its results.csv is not the rows of sweep 'big' ({this}) its sweep.json names: {names}" in line, line
    assert line.endswith("remove the folder's results.csv and sweep.json to start this sweep there"), line
    assert _snapshot(folder) == before


def test_samples_in_grid_mode_is_refused(tmp_path, capsys):
    """Issue 33 trial, item 6: ``samples = 7`` in a grid sweep was silently ignored (the grid
    ran its 4 combinations)."""
    grid = {k: v for k, v in BIG.items() if k != "samples"}
    grid.update(mode="grid", parameters={"payload_mass": {"values": [0.0, 0.1]}, "delay_steps": {"values": [0, 1]}})
    assert sweep_from_dict(grid, source="g.toml").mode == "grid"  # without samples: fine
    with pytest.raises(ValueError) as e:
        sweep_from_dict({**grid, "samples": 7}, source="g.toml")
    says = "samples: only for mode = 'random'; a grid runs every combination (4)"
    assert str(e.value) == f"g.toml: {says}"
    path = tmp_path / "g.toml"
    path.write_text(_toml({**grid, "samples": 7}))
    line = _one_line_error(capsys, cli.main(["sweep", str(path), "--out", str(tmp_path / "o"), "--no-progress"]))
    assert line == f"scara-mj sweep: error: {path}: {says}"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("given", ["", "  "])
def test_an_empty_sweep_argument_says_so(tmp_path, capsys, given):
    """Issue 33 trial, item 4: ``sweep "" --out px`` said "sweep file '.' is a folder"."""
    from scara_mj.scenarios import shipped_sweeps

    line = _one_line_error(capsys, cli.main(["sweep", given, "--out", str(tmp_path / "px"), "--no-progress"]))
    names = ", ".join(shipped_sweeps())
    assert line == f"scara-mj sweep: error: SWEEP: empty; give a sweep file or a shipped sweep's name ({names})"
    assert "payload_mismatch" in names and not (tmp_path / "px").exists()


def test_a_sweep_duration_shorter_than_the_plan_is_refused_at_load(tmp_path, capsys):
    """Issue 33 trial, item 3: a sweep's ``duration`` shorter than the scenario's plan ran
    every sample mid-move (simulate refuses the same [sim] duration); refused at load, with
    the scenario's own check (the same words as simulate's)."""
    from scara_mj.sim.scenario import load_scenario

    sc = load_scenario(scenario_path("paper_path"))
    assert sc.trajectory["duration"] == 2.0  # the plan's end, s
    with pytest.raises(ValueError) as e:
        sweep_from_dict({**BIG, "duration": 1.0}, source="short.toml")
    assert str(e.value) == (
        "short.toml: duration = 1 s is shorter than the quintic plan (2 s): the run would stop mid-move; "
        "give at least 2 s, or leave duration out (the duration of shipped scenario 'paper_path')"
    )
    assert sweep_from_dict({**BIG, "duration": 2.0}).duration == 2.0  # the plan's end itself: fine
    short = _write_sweep(tmp_path, "short", duration=1.0)
    line = _one_line_error(capsys, cli.main(["sweep", str(short), "--out", str(tmp_path / "o"), "--no-progress"]))
    assert line.startswith(f"scara-mj sweep: error: {short}: duration = 1 s is shorter than the quintic plan (2 s)")
    assert not (tmp_path / "o").exists()
    # simulate's refusal of the same duration in [sim]: the same sentence after the key
    scen = tmp_path / "p.toml"
    scen.write_text(scenario_path("paper_path").read_text().replace("duration = 2.5", "duration = 1.0"))
    line = _one_line_error(capsys, cli.main(["simulate", str(scen), "--out", str(tmp_path / "so"), "--no-progress"]))
    assert "[sim] duration = 1 s is shorter than the quintic plan (2 s): the run would stop mid-move" in line, line
