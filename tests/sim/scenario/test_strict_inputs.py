"""Strict input types: a boolean is a TOML boolean, a number a number, a string a string,
in every section of a scenario and in controller settings (built-in and user controllers,
through their signature or a declared schema). Each refusal is one line naming the key."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scara_mj.control import make_controller
from scara_mj.control.controllers import Controller
from scara_mj.model.params import ScaraParams
from scara_mj.scenarios import SCENARIO_DIR, shipped_scenarios
from scara_mj.sim import SimulationError
from scara_mj.sim.scenario import ScenarioError, check_scenario, run, scenario_from_dict

PATH = {"trajectory": {"type": "quintic", "q0": [0.0, 0.3, 0.05], "qf": [0.3, 0.6, 0.1], "duration": 0.2}}


def _scenario(**tables):
    data = copy.deepcopy(PATH)
    for k, v in tables.items():
        data[k] = v
    return scenario_from_dict(data, source="s.toml")


@pytest.mark.parametrize(
    "tables, key",
    [
        ({"controller": {"name": "sdre", "settings": {"integral": "false"}}}, "integral"),
        ({"controller": {"name": "pd", "settings": {"integral": "yes"}}}, "integral"),
        ({"controller": {"name": "sdre", "settings": {"q_weights": "9 9 1e4"}}}, "q_weights"),
        ({"controller": {"name": "sdre", "settings": {"ctrb_tol": True}}}, "ctrb_tol"),
        ({"controller": {"name": "sdre", "settings": {"structure": 1}}}, "structure"),
        ({"params": {"preset": "paper", "link1_mass": "0.25"}}, "link1_mass"),
        ({"params": {"preset": "paper", "link1_mass": True}}, "link1_mass"),
        ({"params": {"preset": "paper", "gravity": "0 0 -9.81"}}, "gravity"),
        ({"params": {"preset": "paper", "damping": [0.0, "0.1", 0.0]}}, "damping[1]"),
        ({"params": {"preset": 3}}, "preset"),
        ({"sim": {"seed": 1.5}}, "seed"),
        ({"sim": {"sleep": "true"}}, "sleep"),
        ({"sim": {"control_rate": "1000"}}, "control_rate"),
    ],
)
def test_wrong_types_are_refused_by_name(tables, key):
    # the tables' schemas refuse at load, the controller's settings when check_scenario builds it
    with pytest.raises(ScenarioError) as e:
        check_scenario(_scenario(**tables))
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("s.toml") and key in msg, msg


def test_right_types_still_load():
    sc = _scenario(
        controller={"name": "sdre", "settings": {"integral": False, "q_weights": [9, 9, 1e4], "ctrb_tol": 1e-9}},
        params={"preset": "paper", "link1_mass": 0.3, "gravity": [0, 0, -9.81]},
    )
    assert sc.params.link1_mass == 0.3 and sc.controller_settings["integral"] is False


class TypedByAnnotation(Controller):
    def __init__(self, gain: float = 1.0, verbose: bool = False, label: str = "x"):
        self.gain, self.verbose = gain, verbose

    def __call__(self, t, q, qd, ref):
        return np.zeros(3)


class TypedBySchema(Controller):
    settings_schema = {"weights": "numbers", "mode": "str", "tuned": "bool"}

    def __init__(self, weights=None, mode=None, tuned=None):
        pass

    def __call__(self, t, q, qd, ref):
        return np.zeros(3)


@pytest.mark.parametrize(
    "cls, settings, key",
    [
        (TypedByAnnotation, {"gain": "2"}, "gain"),
        (TypedByAnnotation, {"verbose": "false"}, "verbose"),
        (TypedByAnnotation, {"label": 3}, "label"),
        (TypedBySchema, {"weights": "1,2"}, "weights"),
        (TypedBySchema, {"mode": True}, "mode"),
        (TypedBySchema, {"tuned": 0}, "tuned"),
    ],
)
def test_user_controllers_are_checked_by_signature_or_schema(cls, settings, key):
    with pytest.raises(ValueError, match=f"setting {key} ="):
        make_controller(cls, **settings)
    make_controller(TypedByAnnotation, gain=2, verbose=True, label="y")
    make_controller(TypedBySchema, weights=[1.0, 2.0], mode="a", tuned=False)


def test_params_api_refuses_strings_and_booleans():
    with pytest.raises(ValueError, match="link1_mass = '0.25': expected a number, got str"):
        ScaraParams(link1_mass="0.25")
    with pytest.raises(ValueError, match="link1_mass = True: expected a number, got bool"):
        ScaraParams(link1_mass=True)
    with pytest.raises(ValueError, match="gravity = '0 0 -9.81': expected a list of 3 numbers, got str"):
        ScaraParams(gravity="0 0 -9.81")
    assert ScaraParams(link1_mass=np.float64(0.3), gravity=np.array([0.0, 0.0, -9.81])).link1_mass == 0.3


# ---- property test: mutated shipped scenarios ----------------------------------------------
SHIPPED = {n: tomllib.loads((SCENARIO_DIR / f"{n}.toml").read_text()) for n in shipped_scenarios()}
BAD_VALUES = [
    "text",
    "",
    True,
    False,
    math.nan,
    math.inf,
    -math.inf,
    -1.0,
    0,
    1e300,
    -1e300,
    [],
    [1.0],
    {},
    [1.0, "a", 3.0],
    [math.nan, 0.0, 0.0],
    {"x": 1},
]


def _leaves(d, path=()):
    """Every key path, into tables and arrays of tables ([[trajectory.objects]])."""
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, path + (k,))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _leaves(x, path + (k, i))
        yield path + (k,)


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = copy.deepcopy(SHIPPED[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_leaves(data))
        path = draw(st.sampled_from(paths))
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "delete", "extra"]))
        if action == "replace":
            parent[path[-1]] = draw(st.sampled_from(BAD_VALUES))
        elif action == "delete":
            del parent[path[-1]]
        else:
            parent[f"bogus_{path[-1]}"] = draw(st.sampled_from(BAD_VALUES))
    return name, data


@settings(
    max_examples=150, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(mutated())
def test_mutated_scenarios_are_refused_in_one_line_or_run(case):
    name, data = case
    src = f"{name}-mutated.toml"
    try:
        sc = scenario_from_dict(data, source=src)
        check_scenario(sc)
    except ScenarioError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith(src), msg
        return
    try:
        log = run(sc, duration=4 / sc.sim.control_rate)  # four control periods
    except SimulationError:
        return  # the project's own error, with the partial log
    assert len(log) == 4 and np.all(np.isfinite(log.q))


@pytest.mark.parametrize(
    "data, key",
    [
        ({"parameters": {"integral": {"values": ["false", True]}}}, "integral"),
        ({"parameters": {"payload_mass": {"values": [0.1, "0.2"]}}}, "payload_mass"),
        ({"parameters": {"delay_steps": {"values": [1.5]}}}, "delay_steps"),
        ({"parameters": {"controller": {"values": [3]}}}, "controller"),
        ({"parameters": {"payload_mass": {"values": [0.1]}}, "success_error": True}, "success_error"),
        ({"parameters": {"payload_mass": {"values": [0.1]}}, "duration": "2"}, "duration"),
    ],
)
def test_sweep_files_are_typed_too(data, key):
    from scara_mj.studies.sweep import sweep_from_dict

    with pytest.raises(ValueError, match=key):
        sweep_from_dict(data, source="w.toml")
