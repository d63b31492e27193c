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
from scara_mj.sim.scenario import ScenarioError, check_scenario, load_scenario

ROOT = Path(__file__).resolve().parents[3]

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


@pytest.fixture(autouse=True)
def _forget_the_plugin_module():
    """Each test writes its own ``settings_kinds_plugin.py`` beside its scenario: the module of
    that name is forgotten around every test (a name is imported once per process, and
    another folder's file of that name is refused, not silently reused)."""
    sys.modules.pop("settings_kinds_plugin", None)
    yield
    sys.modules.pop("settings_kinds_plugin", None)


def _scenario(tmp_path: Path, settings: str, cls: str = "Carry") -> Path:
    (tmp_path / "settings_kinds_plugin.py").write_text(PLUGIN)
    f = tmp_path / "s.toml"
    f.write_text(
        f'[controller]\nname = "settings_kinds_plugin:{cls}"\n[controller.settings]\n{settings}\n'
        '[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.05\n'
    )
    return f


def _refusal(tmp_path: Path, settings: str, cls: str = "Carry") -> str:
    sc = load_scenario(_scenario(tmp_path, settings, cls))  # loading builds no controller
    with pytest.raises(ScenarioError) as e:
        check_scenario(sc)  # the check before a run builds it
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
def test_a_bad_setting_is_refused_before_the_run_naming_the_key_and_the_range(tmp_path, settings, message):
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
    (rows,) = [
        rows
        for table in scara_docs.schema_tables("scenario")
        if not isinstance(table, str)
        for title, _, rows in [table]
        if title.startswith("[controller.settings]")
    ]
    for kind, text in SETTING_KINDS.items():
        assert re.search(rf"^\| `{kind}` \| \S", scenarios, re.M), f"{kind}: not in the scenario guide's table"
        assert f'`"{kind}"`' in controllers, f"{kind}: not in the controller guide"
        assert (kind, text) in rows, f"{kind}: not in the generated reference"
        assert f"| `{kind}` | {text} |" in scenarios, f"{kind}: the guide's generated table is not up to date"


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


# ---- item 8: identify's options, checked at entry and named as the user wrote them -----------
RATE_HZ = 1000.0  # the synthetic log's sampling rate: its Nyquist frequency is 500 Hz


@pytest.fixture(scope="module")
def synthetic_log(tmp_path_factory):
    """A 3 s log at 1 kHz (the options are checked before any fit, so any motion does)."""
    t = np.arange(3000) / RATE_HZ
    q = np.stack([0.3 * np.sin(4.4 * t), 0.5 + 0.4 * np.sin(6.9 * t), 0.05 + 0.02 * np.sin(5.7 * t)], axis=1)
    tau = np.random.default_rng(0).normal(size=q.shape)
    path = tmp_path_factory.mktemp("ident") / "log.npz"
    np.savez(path, t=t, q=q, tau=tau)
    return path


def _identify_cli(capsys, *args) -> tuple[int, str]:
    from scara_mj.apps.cli import main

    code = main(["identify", *map(str, args)])
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf", "500", "600"])
def test_identify_refuses_a_cutoff_outside_0_and_the_nyquist_frequency_naming_the_option(
    synthetic_log, tmp_path, capsys, value
):
    out = tmp_path / "p.toml"
    code, err = _identify_cli(capsys, synthetic_log, "--out", out, "--cutoff-hz", value)
    shown = f"{float(value):g}"
    assert code == 2 and err == (
        f"scara-mj identify: error: --cutoff-hz = {shown}: must be > 0 Hz and below the Nyquist frequency "
        f"{0.5 * RATE_HZ:g} Hz of log '{synthetic_log}'"
    ), err
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--emulate-sensors", "--encoder-bits", "40"],
            "--encoder-bits = 40: must be an integer in [8, 32] (bits a turn)",
        ),
        (
            ["--emulate-sensors", "--force-noise", "0.7"],
            "--force-noise = 0.7: must lie in [0, 0.5) (a fraction of the force limits)",
        ),
        (["--emulate-sensors", "--force-noise", "nan"], "--force-noise = nan: must lie in [0, 0.5)"),
        (["--emulate-sensors", "--seed", "-1"], "--seed = -1: must be an integer >= 0"),
        # set without the flag that uses them: they would be ignored
        (["--encoder-bits", "12"], "--encoder-bits: only with --emulate-sensors"),
        (["--seed", "3"], "--seed: only with --emulate-sensors"),
    ],
)
def test_identify_sensor_options_are_named_with_their_range(synthetic_log, tmp_path, capsys, args, message):
    code, err = _identify_cli(capsys, synthetic_log, "--out", tmp_path / "p.toml", *args)
    assert code == 2 and err.startswith(f"scara-mj identify: error: {message}"), err
    assert "slow_window_s" not in err and "emulate" not in err.split("error: ")[1].split(":")[0]


def _opt_error(call) -> str:
    from scara_mj.model.identify import OptionError

    with pytest.raises(OptionError) as e:
        call()
    return str(e.value)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"cutoff_hz": 0}, "cutoff_hz = 0: must be > 0 Hz and below the Nyquist frequency 500 Hz of the log"),
        ({"cutoff_hz": -5.0}, "cutoff_hz = -5: must be > 0 Hz and below the Nyquist frequency 500 Hz of the log"),
        ({"cutoff_hz": math.nan}, "cutoff_hz = nan: must be > 0 Hz"),
        ({"cutoff_hz": "20"}, "cutoff_hz = '20': must be > 0 Hz"),
        ({"decimate": 0}, "decimate = 0: must be an integer >= 1"),
        ({"trim_s": -1.0}, "trim_s = -1: must be >= 0 s"),
        ({"trim_s": 5.0}, "trim_s = 5: must be >= 0 s and below half the log's duration (1.5 s)"),
        ({"slow_fraction": math.nan}, "slow_fraction = nan: must lie in (0, 1)"),
        ({"slow_window_s": 3.0}, "slow_window_s = 3: must lie in [0, 2] s"),
        ({"lags": 0}, "lags = 0: must be an integer in [1, 200]"),
        ({"reversals": "no"}, "reversals = 'no': choose one of 'auto', 'exclude', 'keep'"),
        ({"hold": "later"}, "hold = 'later': choose 'zoh'"),
    ],
)
def test_identify_checks_its_arguments_by_their_python_names(synthetic_log, options, message):
    from scara_mj.model.identify import identify

    z = np.load(synthetic_log)
    assert _opt_error(lambda: identify(z["t"], z["q"], z["tau"], **options)).startswith(message)


def test_the_other_identification_functions_check_theirs(synthetic_log, tmp_path):
    from scara_mj.model.identify import derivatives, emulate_sensors, prepare
    from scara_mj.model.params import preset
    from scara_mj.studies.identification import check_prediction, identify_log

    z = np.load(synthetic_log)
    t, q, tau = z["t"], z["q"], z["tau"]
    nyq = "cutoff_hz = 0: must be > 0 Hz and below the Nyquist frequency 500 Hz of"
    assert _opt_error(lambda: derivatives(t, q, cutoff_hz=0)).startswith(nyq)
    assert _opt_error(lambda: prepare(t, q, tau, cutoff_hz=0)).startswith(nyq)
    assert _opt_error(lambda: check_prediction(preset("paper"), t, q, tau, cutoff_hz=0)).startswith(nyq)
    assert _opt_error(lambda: identify_log(synthetic_log, tmp_path / "p.toml", cutoff_hz=0)) == (
        f"{nyq} log '{synthetic_log}'"
    )
    assert _opt_error(lambda: emulate_sensors(preset("paper"), q, tau, seed=-1)) == "seed = -1: must be an integer >= 0"
    with pytest.raises(ValueError, match=re.escape("emulate: unknown key(s) 'bits'; allowed: encoder_bits")):
        identify_log(synthetic_log, tmp_path / "p.toml", emulate={"bits": 12})
    with pytest.raises(ValueError, match=re.escape("gravity = (0, 0, nan): expected 3 finite numbers")):
        from scara_mj.model.identify import identify

        identify(t, q, tau, gravity=(0, 0, math.nan))
    assert not (tmp_path / "p.toml").exists()


# ---- item 19: metrics.json's controller name and overshoot -------------------------------------
def _log(t, q, q_ref, q_end=None):
    from scara_mj.sim.log import SimLog

    z = np.zeros_like(q)
    meta = {} if q_end is None else {"q_end": list(q_end)}
    return SimLog(t, q, z, q_ref, z, z, z, z, z, np.zeros(len(t), bool), meta=meta)


def _second_order_step(t, a, b, zeta, wn):
    """The unit-gain second-order response from rest at a to a step to b (closed form)."""
    wd = wn * math.sqrt(1.0 - zeta**2)
    return b - (b - a) * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t))


def test_the_overshoot_of_a_second_order_step_is_its_closed_form():
    from scara_mj.model.params import preset
    from scara_mj.sim.log import compute_metrics

    t = np.arange(0.0, 3.0, 1e-4)
    a, b = np.array([0.0, 1.0, 0.02]), np.array([0.8, 0.2, 0.12])  # theta2 moves down
    zeta = np.array([0.2, 0.5, 0.7])
    q = np.stack([_second_order_step(t, a[j], b[j], zeta[j], 12.0) for j in range(3)], axis=1)
    m = compute_metrics(_log(t, q, np.tile(b, (len(t), 1))), preset("paper"))
    exact = 100.0 * np.exp(-zeta * np.pi / np.sqrt(1.0 - zeta**2))
    # sampled every 1e-4 s: the peak is missed by at most (wd dt)^2 / 2 of the oscillation
    np.testing.assert_allclose(m["overshoot_percent"], exact, rtol=1e-5)
    assert m["overshoot_null_reason"] == [None, None, None]


def test_a_point_to_point_move_tracked_exactly_has_no_overshoot_and_a_joint_at_rest_none():
    from scara_mj.model.params import preset
    from scara_mj.sim.log import compute_metrics

    t = np.linspace(0.0, 1.0, 1001)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5  # a quintic from rest to rest
    ref = np.stack([0.5 * s, -0.3 * s, np.full_like(t, 0.05)], axis=1)
    m = compute_metrics(_log(t, ref.copy(), ref), preset("paper"))
    assert m["overshoot_percent"][:2] == [0.0, 0.0] and m["overshoot_percent"][2] is None
    assert m["overshoot_null_reason"][2].startswith("no move: start and end differ by 0 m")


def test_a_reference_that_goes_out_and_back_has_no_overshoot():
    from scara_mj.model.params import preset
    from scara_mj.sim.log import compute_metrics

    # out to 1 and back to 0.1: relative to the net move of 0.1 this read 900 %
    t = np.linspace(0.0, 2.0, 2001)
    out_and_back = np.where(t < 1.0, t, 1.0 - 0.9 * (t - 1.0))
    ref = np.stack([out_and_back, out_and_back, np.full_like(t, 0.05)], axis=1)
    m = compute_metrics(_log(t, ref + 1e-4, ref), preset("paper"))
    assert m["overshoot_percent"] == [None, None, None]
    assert (
        m["overshoot_null_reason"][0]
        == "the reference is not one move from start to end (it turns back or passes an end)"
    )


def test_a_pick_and_place_run_reports_no_overshoot_of_57_to_97_percent():
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import run_scenario

    sc = load_scenario(scenario_path("pick_and_place_fast"))
    log, m = run_scenario(sc, None)
    assert max(m["max_error_rad_rad_m"]) < 1e-3  # tracked closely...
    for j, x in enumerate(m["overshoot_percent"]):  # ...so an overshoot, where given, is small
        assert (x is None and m["overshoot_null_reason"][j]) or (x is not None and x < 1.0), (j, x)


def test_the_metrics_controller_is_the_plug_ins_declared_name(tmp_path):
    from scara_mj.sim.scenario import run_scenario

    (tmp_path / "settings_kinds_named.py").write_text(
        textwrap.dedent("""
        from scara_mj.control.controllers.pd import PDGravityController

        class Declared(PDGravityController):
            name = "my_pd"

        class Unnamed(Declared):
            pass
        """)
    )
    names = {}
    for cls in ("Declared", "Unnamed"):
        f = tmp_path / f"{cls}.toml"
        f.write_text(
            f'[controller]\nname = "settings_kinds_named:{cls}"\n'
            '[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.05\n'
        )
        _, m = run_scenario(load_scenario(f), None)
        names[cls] = m["controller"]
    assert names == {"Declared": "my_pd", "Unnamed": "Unnamed"}  # not the module:Class spec
    doc = (ROOT / "docs" / "metrics.md").read_text()
    row = next(ln for ln in doc.splitlines() if ln.startswith("| `controller` |"))
    assert "the `name` attribute" in row and "a plug-in's declared `name`" in row
    assert "a subclass that sets no `name` of its own is named by its class" in row


def test_a_verdict_of_something_else_than_metrics_is_refused_by_name():
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import load_scenario, scenario_verdict

    with pytest.raises(TypeError, match=r"^metrics: the run's metrics .* got list$"):
        scenario_verdict(load_scenario(scenario_path("paper_fixed_point")), [1.0])
