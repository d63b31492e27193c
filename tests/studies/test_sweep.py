import csv

import pytest

from scara_mj.apps import cli
from scara_mj.studies.sweep import load_sweep, run_sweep, sample_specs, sweep_from_dict

TINY = {
    "name": "tiny",
    "scenario": "paper_path",
    "mode": "random",
    "samples": 4,
    "seed": 5,
    "duration": 2.0,
    "parameters": {
        "controller": {"values": ["sdre", "lqr"]},
        "payload_mass": {"low": 0.0, "high": 0.2},
        "noise_std": {"low": 0.0, "high": 1e-4},
        "delay_steps": {"values": [0, 1]},
    },
}


def _table(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_samples_are_seeded_and_deterministic():
    a, b = sample_specs(sweep_from_dict(TINY)), sample_specs(sweep_from_dict(TINY))
    assert a == b and len(a) == 4 and len({s["seed"] for s in a}) == 4
    grid = sweep_from_dict(
        {"parameters": {"payload_mass": {"values": [0, 0.1]}, "integral": {"values": [False, True]}}}
    )
    assert len(sample_specs(grid)) == 4


def test_local_cluster_gives_the_same_table_as_the_pool(tmp_path):
    spec = sweep_from_dict(TINY)
    s1 = run_sweep(spec, tmp_path / "pool", workers=2, progress=False)
    s2 = run_sweep(spec, tmp_path / "dask", workers=2, local_cluster=True, progress=False)
    assert s1["ok"] == s2["ok"] == 4
    assert "LocalCluster" in s2["executor"] and "process pool" in s1["executor"]
    assert _table(tmp_path / "pool" / "table.csv") == _table(tmp_path / "dask" / "table.csv")


def test_failing_sample_is_recorded_and_sweep_goes_on(tmp_path, monkeypatch):
    import scara_mj.studies.sweep as sw

    spec = sweep_from_dict(TINY)
    real = sw.sample_specs

    def with_failure(s):
        out = real(s)
        out[2]["raise"] = "boom in worker"
        return out

    monkeypatch.setattr(sw, "sample_specs", with_failure)
    summary = run_sweep(spec, tmp_path / "f", workers=1, progress=False)
    rows = _table(tmp_path / "f" / "table.csv")
    assert summary["failed"] == 1 and summary["ok"] == 3
    bad = [r for r in rows if r["status"] == "failed"]
    assert len(bad) == 1 and bad[0]["index"] == "2" and "boom in worker" in bad[0]["error"]


def test_interrupted_sweep_resumes_without_redoing(tmp_path):
    spec = sweep_from_dict(TINY)
    out = tmp_path / "r"
    run_sweep(spec, out, workers=1, progress=False)
    full = _table(out / "table.csv")
    # Simulate an interruption: keep two finished rows and a torn third line.
    lines = (out / "results.csv").read_text().splitlines()
    (out / "results.csv").write_text("\n".join(lines[:3]) + "\n" + lines[3][:20])
    summary = run_sweep(spec, out, workers=1, progress=False)
    assert summary["resumed"] == 2 and summary["ran_now"] == 2
    assert _table(out / "table.csv") == full  # identical numbers after the resume


@pytest.mark.parametrize(
    "patch,needle",
    [
        ({"parameters": {"payload": {"values": [0]}}}, "unknown parameter 'payload'"),
        ({"mode": "grid", "parameters": {"payload_mass": {"low": 0, "high": 1}}}, "grid needs values"),
        ({"samples": 0}, "samples"),
        ({"scenario": "nope"}, "scenario"),
        ({"parameters": {"controller": {"values": ["zzz"]}}}, "zzz"),
        ({"colour": 1}, "'colour'"),
    ],
)
def test_bad_sweep_files(patch, needle):
    data = dict(TINY)
    data.update(patch)
    with pytest.raises(ValueError, match=needle):
        sweep_from_dict(data)


def test_sweep_cli_writes_table_and_figures(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(
        'scenario = "paper_path"\nmode = "grid"\nduration = 2.0\n'
        '[parameters]\npayload_mass = { values = [0.0, 0.1] }\ncontroller = { values = ["pd"] }\n'
    )
    assert cli.main(["sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--no-progress"]) == 0
    assert "2 samples" in capsys.readouterr().out
    assert (tmp_path / "o" / "sweep_payload_mass.png").stat().st_size > 0
    assert (tmp_path / "o" / "sweep_success.png").stat().st_size > 0
    assert load_sweep(f).scenario.endswith("paper_path.toml")


def test_same_sweep_runs_against_a_scheduler_address(tmp_path):
    from dask.distributed import LocalCluster

    spec = sweep_from_dict({**TINY, "samples": 2})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        s = run_sweep(spec, tmp_path / "addr", scheduler=cluster.scheduler_address, progress=False)
    assert s["ok"] == 2 and cluster.scheduler_address in s["executor"]
    pool = run_sweep(spec, tmp_path / "pool", workers=1, progress=False)
    assert pool["ok"] == 2
    assert _table(tmp_path / "addr" / "table.csv") == _table(tmp_path / "pool" / "table.csv")
