"""Settings of every kind are refused at load when not finite, empty or out of their declared
range, by a message naming the key (the entry of a list) and the range allowed (issue 33,
item 15); identify's options are checked at entry, named as the user wrote them (item 8);
metrics.json's ``controller`` and ``overshoot_percent`` mean what docs/metrics.md says
(item 19)."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from scara_mj.control import Controller
from scara_mj.control.controllers.registry import SETTING_KINDS, make_controller
from scara_mj.schema import Field, SchemaError, check_value
from scara_mj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]

# A plug-in beside its scenario, as an author writes it. The module name is unique to this
# file: another test's module of the same name would be the one imported (the module cache).
PLUGIN = textwrap.dedent("""
    import numpy as np
    from scara_mj.control import Controller

    class Carry(Controller):
        settings_schema = {
            "kp": "numbers3",
            "kd": "numbers3 >= 0",
            "carry_gain": "number",
            "w": "numbers",
            "horizon": "integer in [1, 10]",
            "rate": "number in (0, 1]",
            "extra": "any",
        }

        def __init__(self, **kw):
            self.kw = kw

        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

    class Annotated(Controller):
        def __init__(self, horizon: int = 3, gain: float = 1.0, kp=(1.0, 2.0, 3.0)):
            self.horizon = horizon

        def __call__(self, t, q, qd, ref):
            return np.zeros(3)
""")


def _scenario(tmp_path: Path, settings: str, cls: str = "Carry") -> Path:
    (tmp_path / "settings_kinds_plugin.py").write_text(PLUGIN)
    f = tmp_path / "s.toml"
    f.write_text(
        f'[controller]\nname = "settings_kinds_plugin:{cls}"\n[controller.settings]\n{settings}\n'
        '[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.05\n'
    )
    return f


def _refusal(tmp_path: Path, settings: str, cls: str = "Carry") -> str:
    with pytest.raises(ValueError) as e:
        load_scenario(_scenario(tmp_path, settings, cls))
    msg = str(e.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "settings, message",
    [
        # non-finite numbers, named by key and entry, with the range allowed
        (
            "kp = [nan, 40, 2000]",
            "setting kp[0] = nan is not finite; expected a finite number or a list of 3 finite numbers",
        ),
        ("carry_gain = nan", "setting carry_gain = nan is not finite; expected a finite number"),
        ("carry_gain = -inf", "setting carry_gain = -inf is not finite; expected a finite number"),
        (
            "kd = [1.0, inf, 2.0]",
            "setting kd[1] = inf is not finite; expected a finite number or a list of 3 finite numbers, each >= 0",
        ),
        ("w = [[1.0, 2.0], [3.0, nan]]", "setting w[1][1] = nan is not finite"),
        # an empty list where numbers are required
        ("w = []", "setting w = []: expected a finite number or a non-empty list of finite numbers, got an empty list"),
        # the entry that is not a number
        (
            "kp = [1.0, 'a', 3.0]",
            "setting kp[1] = 'a' is not a number; expected a finite number or a list of 3 finite numbers",
        ),
        ("w = [1.0, true]", "setting w[1] = True is not a number"),
        (
            "kp = [1.0, 2.0]",
            "setting kp = [1.0, 2.0]: expected a finite number or a list of 3 finite numbers, got 2 numbers",
        ),
        # declared ranges
        ("kd = [1.0, -2.0, 3.0]", "setting kd[1] = -2.0: must be >= 0"),
        ("kd = -1.0", "setting kd = -1.0: must be >= 0"),
        ("rate = 0.0", "setting rate = 0.0: must lie in (0, 1]"),
        ("rate = 1.5", "setting rate = 1.5: must lie in (0, 1]"),
        # the integer kind
        ("horizon = 2.5", "setting horizon = 2.5: expected an integer in [1, 10], got float"),
        ("horizon = 2.0", "setting horizon = 2.0: expected an integer in [1, 10], got float"),
        ("horizon = true", "setting horizon = True: expected an integer in [1, 10], got bool"),
        ("horizon = 0", "setting horizon = 0: must lie in [1, 10]"),
        ("horizon = 11", "setting horizon = 11: must lie in [1, 10]"),
    ],
)
def test_a_bad_setting_is_refused_at_load_naming_the_key_and_the_range(tmp_path, settings, message):
    msg = _refusal(tmp_path, settings)
    assert msg.startswith(f"{tmp_path / 's.toml'}: [controller] controller 'settings_kinds_plugin:Carry': "), msg
    assert message in msg, msg


def test_good_settings_of_every_kind_load(tmp_path):
    sc = load_scenario(
        _scenario(
            tmp_path,
            "kp = [1.0, 40, 2000]\nkd = 0.0\ncarry_gain = -3.5\nw = [[1.0], [2.0, 3.0]]\nhorizon = 10\nrate = 1.0\n"
            'extra = {a = "anything"}',
        )
    )
    assert sc.controller_settings["horizon"] == 10 and sc.controller_settings["extra"] == {"a": "anything"}


def test_a_nan_gain_that_acts_only_at_a_grasp_no_longer_runs(tmp_path):
    # it ran to a PASS before (the gain is never used without a grasp): now one line, exit 2
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "scara_mj.apps.cli",
            "simulate",
            str(_scenario(tmp_path, "carry_gain = nan")),
            "--out",
            str(tmp_path / "o"),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "setting carry_gain = nan is not finite" in lines[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "settings, message",
    [
        ("horizon = 2.5", "setting horizon = 2.5: expected an integer, got float"),  # an int annotation
        ("gain = nan", "setting gain = nan is not finite; expected a finite number"),  # a float annotation
        ("kp = [1.0, nan, 3.0]", "setting kp[1] = nan is not finite"),  # a default of 3 numbers
    ],
)
def test_kinds_read_from_the_constructor_refuse_the_same(tmp_path, settings, message):
    assert message in _refusal(tmp_path, settings, "Annotated")


@pytest.mark.parametrize(
    "kind, message",
    [
        (
            "numbers4",
            "settings_schema['x'] = 'numbers4': choose one of bool, str, number, integer, numbers, numbers3, any",
        ),
        ("str >= 0", "settings_schema['x'] = 'str >= 0': bounds apply to number, integer, numbers, numbers3 only"),
        ("number in [2, 1]", "settings_schema['x'] = 'number in [2, 1]': the lower bound must be below the upper one"),
        ("number >= a", "settings_schema['x'] = 'number >= a': choose one of"),
    ],
)
def test_a_declaration_that_is_not_a_kind_is_refused_naming_it(kind, message):
    class Declared(Controller):
        settings_schema = {"x": kind}

        def __init__(self, x=None):
            pass

        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

    with pytest.raises(ValueError) as e:
        make_controller(Declared)  # refused even when the setting is not given
    assert str(e.value).startswith("controller 'Declared': " + message), str(e.value)


def test_a_builtin_names_the_entry_and_the_range_of_a_bad_gain():
    from scara_mj.control.controllers.pd import PDGravityController

    with pytest.raises(
        ValueError,
        match=re.escape("kp = [nan, 40, 2000]: kp[0] = nan is not finite; every entry must be finite and >= 0"),
    ):
        PDGravityController(kp=[math.nan, 40, 2000])
    with pytest.raises(ValueError, match=re.escape("kd = [1, -1, 2]: every entry must be >= 0 (kd[1] = -1.0)")):
        PDGravityController(kd=[1, -1, 2])


def test_every_setting_kind_is_documented_in_the_guide_and_the_generated_reference():
    scenarios = (ROOT / "docs" / "guide" / "scenarios.md").read_text()
    controllers = (ROOT / "docs" / "guide" / "controllers.md").read_text()
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import scara_docs
    finally:
        sys.path.pop(0)
    generated = "\n".join(scara_docs.schema_rst("scenario"))
    for kind, text in SETTING_KINDS.items():
        assert re.search(rf"^\| `{kind}` \| \S", scenarios, re.M), f"{kind}: not in the scenario guide's table"
        assert f'`"{kind}"`' in controllers, f"{kind}: not in the controller guide"
        assert f"``{kind}``\n     - {text}" in generated, f"{kind}: not in the generated reference"


# ---- the file schemas (scenario tables, worlds, trajectory types, sweeps) ---------------------
@pytest.mark.parametrize(
    "value, field, message",
    [
        # a non-finite number states the range, with its unit
        (math.nan, Field("pos", high=3600.0, unit="s"), "k = nan: expected a finite number in (0, 3600] s"),
        (7200.0, Field("pos", high=3600.0, unit="s"), "k = 7200.0: must lie in (0, 3600] s"),
        (math.nan, Field("pos", low=1.0, high=1e5, unit="Hz"), "k = nan: expected a finite number in [1, 100000] Hz"),
        (math.nan, "pos", "k = nan: expected a finite number > 0"),
        (math.inf, "unit", "k = inf: expected a finite number in [0, 1]"),
        # the entry of a vector
        ([1.0, math.nan, 0.0], "vec3nonneg", "k[1] = nan is not finite; expected a list of 3 finite numbers >= 0"),
        ([1.0, "a", 0.0], "vec3", "k[1] = 'a' is not a number; expected a list of 3 finite numbers"),
        ([1.0, -1.0, 0.0], "vec3nonneg", "k = [1.0, -1.0, 0.0]: entries must be >= 0 (k[1] = -1.0)"),
        ([1.0, 2.0], "vec3", "k = [1.0, 2.0]: expected a list of 3 finite numbers, got 2"),
        ([0.1, math.inf], "xy", "k[1] = inf is not finite; expected [x, y], 2 finite numbers"),
        ([[1.0, 2.0, math.nan]], "vec3list", "k[0][2] = nan is not finite"),
        # a vector field's low and high hold for every entry (they were not checked)
        (
            [0.5, 0.5, 2.0],
            Field("vec3", low=0.0, high=1.0, unit="m"),
            "k = [0.5, 0.5, 2.0]: entries must lie in [0, 1] (k[2] = 2.0)",
        ),
        # integers state their range
        (2.5, "int", "k = 2.5: expected an integer >= 0"),
        (0, "count", "k = 0: must lie in [1, 1000]"),
        (2_000_000, Field("count", high=1_000_000), "k = 2000000: must lie in [1, 1000000]"),
    ],
)
def test_a_schema_value_is_refused_naming_the_entry_and_the_range(value, field, message):
    with pytest.raises(SchemaError) as e:
        check_value("f.toml: [t]", "k", value, field)
    assert str(e.value).startswith(f"f.toml: [t] {message}"), str(e.value)


def test_a_schema_range_is_stated_in_the_generated_reference():
    from scara_mj.schema import table_doc
    from scara_mj.sim.scenario import SIM_FIELDS

    kinds = {row[0]: row[1] for row in table_doc(SIM_FIELDS)}
    assert kinds["duration"] == "a finite number in (0, 3600]"  # was "> 0, in [-inf, 3600]"
    assert kinds["control_rate"] == "a finite number in [1, 100000]"


def test_low_and_high_on_a_kind_without_numbers_is_refused():
    with pytest.raises(ValueError, match="Field kind 'str': low and high apply to"):
        Field("str", low=0.0)


@pytest.mark.parametrize(
    "parameter, message",
    [
        (
            {"payload_mass": {"low": 0.0, "high": math.inf}},
            "[parameters] payload_mass: need low <= high, each a finite number >= 0, got 0.0, inf",
        ),
        (
            {"mass_error": {"low": -1.0, "high": 0.2}},
            "[parameters] mass_error: need low <= high, each a finite number > -1",
        ),
        ({"delay_steps": {"values": [0, -1]}}, "[parameters] delay_steps.values: -1 is not an integer >= 0"),
        ({"noise_std": {"values": [math.nan]}}, "[parameters] noise_std.values: nan is not a finite number >= 0"),
        (
            {"integral": {"low": 0, "high": 1}},
            "[parameters] integral: true or false: give values = [...], not low/high",
        ),
    ],
)
def test_a_sweep_parameter_out_of_its_range_is_refused_at_load(parameter, message):
    from scara_mj.studies.sweep import sweep_from_dict

    with pytest.raises(ValueError) as e:
        sweep_from_dict({"mode": "random", "samples": 2, "parameters": parameter}, source="sw.toml")
    assert str(e.value).startswith(f"sw.toml: {message}"), str(e.value)


def test_a_parameter_file_states_the_range_of_a_non_finite_value():
    from scara_mj.model.params import ScaraParams

    with pytest.raises(ValueError, match=re.escape("link1_mass = nan: must be finite (not NaN or inf) and > 0")):
        ScaraParams(link1_mass=math.nan)
    with pytest.raises(ValueError, match=re.escape("damping[1] = inf: must be finite (not NaN or inf) and >= 0")):
        ScaraParams(damping=(0.0, math.inf, 0.0))
