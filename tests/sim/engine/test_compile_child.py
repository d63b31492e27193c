"""A C function requested while numba's cache lacks it is compiled by a child process into
the cache, and the requesting process loads it from there (``scara_mj._numba.request_install``);
with the cache filled no child starts; a child that fails leaves the install to compile in
the process. Each case runs in a fresh interpreter with its own numba cache, on a small C
function whose result has a closed form (twice the sum of its input)."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

MODULE = textwrap.dedent(
    """
    import numpy as np
    from numba import types
    from scara_mj._numba import AddressCall, njit

    def _twice_sum(x, n):
        a = np.zeros(1)
        for i in range(n):
            a[0] += 2.0 * x[i]
        return a[0]

    SIG = types.float64(types.CPointer(types.float64), types.int64)
    CALL = AddressCall("scara_mj_test_twice_sum", _twice_sum, SIG, missing=-1.0)
    _call = CALL.call

    @njit
    def twice_sum(x):
        return _call((x, x.shape[0]))
    """
)

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import scara_mj._numba as N
    if sys.argv[1] == "failing-child":
        N._CHILD = "import sys; sys.exit(3)"
    import twice_kernel as m
    before = float(m.twice_sum(np.arange(4.0)))  # not installed yet: the missing value
    N.request_install([m.CALL])
    started = m.CALL._child is not None
    N.install_requested()
    print(json.dumps({"before": before, "started": started, "hits": m.CALL.cfunc.cache_hits,
                      "value": float(m.twice_sum(np.arange(5.0)))}))
    """
)


def _run(folder, cache, mode="plain"):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, mode], cwd=folder, env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "twice_kernel.py").write_text(MODULE)
    return tmp_path


def test_a_cold_cache_is_filled_by_a_child_and_loaded(folder):
    cache = folder / "cache"
    first = _run(folder, cache)
    assert first["before"] == -1.0  # called before installing: the declared missing value
    assert first["started"] is True
    assert first["hits"] == 1  # loaded from the cache the child filled, not compiled here
    assert first["value"] == pytest.approx(2.0 * sum(range(5)), rel=0, abs=0)
    again = _run(folder, cache)
    assert again["started"] is False  # cached: no child
    assert again["hits"] == 1
    assert again["value"] == 20.0


def test_a_failing_child_leaves_the_compile_to_the_process(folder):
    out = _run(folder, folder / "cache", "failing-child")
    assert out["started"] is True
    assert out["hits"] == 0  # compiled here after the child gave up
    assert out["value"] == 20.0
