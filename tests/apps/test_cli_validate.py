import json

from scara_mj.apps import cli


def test_validate_passes_and_writes_json(tmp_path, capsys):
    out = tmp_path / "v.json"
    assert cli.main(["validate", "--preset", "industrial", "--samples", "50", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "PASS" in text and "FAIL" not in text
    rep = json.loads(out.read_text())
    assert rep["ok"] and rep["samples"] == 50 and set(rep["quantities"]) >= {"M", "bias", "energy"}


def test_validate_random_parameters(capsys):
    assert cli.main(["validate", "--random", "--samples", "120", "--seed", "3"]) == 0
    assert "3 random parameter sets" in capsys.readouterr().out


def test_validate_fails_with_impossible_tolerance(capsys):
    # A tolerance below round-off must FAIL with a non-zero exit: the check can fail.
    assert cli.main(["validate", "--samples", "20", "--tol", "1e-300"]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_bad_params_file_is_one_line_error(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("link1_mass = -2\n")
    assert cli.main(["validate", "--params", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "link1_mass" in err and "must be > 0" in err and len(err.splitlines()) == 1
