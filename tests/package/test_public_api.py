"""The curated public API: every name listed in tests/package/public_api.txt is still exported (in its
package's ``__all__``) and importable. Removing a public name fails here; a new one is added to
the list in the same change (and to CHANGELOG.md)."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

LISTED = [ln.split(":") for ln in (Path(__file__).with_name("public_api.txt")).read_text().split() if ln]


@pytest.mark.parametrize("module,name", LISTED, ids=[f"{m}:{n}" for m, n in LISTED])
def test_a_listed_public_name_is_exported_and_importable(module, name):
    mod = importlib.import_module(module)
    assert name in mod.__all__, f"{module}.__all__ lost {name!r}"
    assert getattr(mod, name) is not None


def test_every_exported_name_is_listed():
    listed = {(m, n) for m, n in LISTED}
    for module in sorted({m for m, _ in LISTED}):
        mod = importlib.import_module(module)
        new = {(module, n) for n in mod.__all__} - listed
        assert not new, f"{sorted(new)}: add them to tests/package/public_api.txt (and CHANGELOG.md)"


def test_import_scara_mj_is_light():
    """The front door loads its names on first use: ``import scara_mj`` loads neither MuJoCo
    nor matplotlib."""
    code = "import sys, scara_mj; print('mujoco' in sys.modules, 'matplotlib' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["False", "False"], r.stderr


PACKAGES = ["scara_mj", "scara_mj.model", "scara_mj.control", "scara_mj.outputs", "scara_mj.studies", "scara_mj.apps"]


@pytest.mark.parametrize("package", PACKAGES)
def test_an_unknown_name_is_refused_naming_the_package(package):
    import importlib
    import re

    mod = importlib.import_module(package)
    with pytest.raises(AttributeError, match=rf"^module {re.escape(repr(package))} has no attribute 'no_such_name'$"):
        _ = mod.no_such_name
