import math

import numpy as np
import pytest

from scara_mj.model.params import PRESETS, ScaraParams, load_params, preset, random_params


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_valid(name):
    p = preset(name)
    assert p.name == name
    assert np.all(p.lower < p.upper)


def test_paper_preset_is_table3_as_design_reads_it():
    p = preset("paper")
    assert (p.link1_length, p.link2_length, p.quill_length) == (0.15, 0.15, 0.25)
    assert (p.link1_mass, p.link2_mass, p.quill_mass) == (0.25, 0.25, 0.15)
    assert p.link1_com == p.link2_com == 0.5
    assert p.link1_inertia == pytest.approx(0.25 * 0.15**2 / 3, rel=1e-15)
    assert p.stiffness == (0.0, 0.0, 0.15)  # k3 as a spring (eq. 23)
    assert p.gravity == (0.0, 0.0, -9.81)
    assert preset("thin_rod").link1_inertia == pytest.approx(0.25 * 0.15**2 / 12, rel=1e-15)


@pytest.mark.parametrize(
    "field,value,needle",
    [
        ("link1_mass", 0.0, "must be > 0"),
        ("quill_mass", -1.0, "must be > 0"),
        ("link2_com", 1.5, "[0, 1]"),
        ("link1_length", math.nan, "finite"),
        ("theta1_range", (1.0, 1.0), "empty range"),
        ("theta2_range", (-4.0, 1.0), "within"),
        ("d3_range", (0.0, 0.5), "within"),
        ("gravity", (0.0, 0.0), "3 numbers"),
        ("damping", (0.0, -1.0, 0.0), "damping[1]"),
        ("force_limits", (1.0, 0.0, 1.0), "force_limits[1]"),
        ("payload_mass", -0.1, ">= 0"),
        ("link1_inertia", "heavy", "expected a number, got str"),
    ],
)
def test_bad_values_name_the_field(field, value, needle):
    with pytest.raises(ValueError) as e:
        ScaraParams(**{field: value})
    msg = str(e.value)
    assert field.split("[")[0] in msg and needle in msg
    assert "\n" not in msg


def test_toml_loading_and_unknown_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('preset = "thin_rod"\nquill_mass = 0.2\ngravity = [0.0, -9.81, 0.0]\n')
    p = load_params(f)
    assert p.quill_mass == 0.2 and p.gravity == (0.0, -9.81, 0.0)
    assert p.link1_inertia == preset("thin_rod").link1_inertia
    f.write_text("quill_mas = 0.2\n")
    with pytest.raises(ValueError, match="quill_mas"):
        load_params(f)
    with pytest.raises(ValueError, match="does not exist"):
        load_params(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="unknown"):
        preset("nope")


def test_random_params_are_valid_and_seeded():
    a = random_params(np.random.default_rng(3))
    b = random_params(np.random.default_rng(3))
    assert a == b
    assert np.linalg.norm(a.gravity) == pytest.approx(9.81, rel=1e-12)
