"""docs/metrics.md lists every field metrics.json has, and metrics.json has no string where
a number belongs (NaN and infinities are null)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from scara_mj.atomic import to_json
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, run, run_scenario, scenario_metrics

DOC = (Path(__file__).resolve().parents[2] / "docs" / "metrics.md").read_text()
DOCUMENTED = set(re.findall(r"^\| `([a-zA-Z_]+)`", DOC, re.M)) | {"pick", "target"}


def _fields(m: dict) -> set[str]:
    out = set()
    for k in m:
        out.add("diag_NAME_final" if k.startswith("diag_") and k.endswith("_final") else k)
    return out


def test_every_metrics_field_is_documented():
    sc = load_scenario(scenario_path("paper_fixed_point"))
    _, m = run_scenario(sc, None)
    # cut short from Python (a scenario's [sim] duration may not be shorter than its plan)
    pp = load_scenario(scenario_path("pick_and_place_fast"))
    mp = scenario_metrics(pp, run(pp, duration=0.3))
    to = load_scenario(scenario_path("standard_cycle"))
    mt = scenario_metrics(to, run(to, duration=0.2))
    assert mp["stopped_before_plan_end"] and mt["stopped_before_plan_end"] and not m["stopped_before_plan_end"]
    fields = _fields(m) | _fields(mp) | _fields(mt) | set(mp["objects"][0]) | set(mt["plan_limits"]) | {"failed"}
    assert fields - DOCUMENTED == set()
    assert "verdict" in m and m["verdict"]["passed"] is True


def test_non_finite_values_are_null_not_strings(tmp_path):
    text = to_json({"settling_time_s": [math.inf, 1.0, math.nan], "x": -math.inf})
    data = json.loads(text)
    assert data == {"settling_time_s": [None, 1.0, None], "x": None}
    assert "inf" not in text and "NaN" not in text
