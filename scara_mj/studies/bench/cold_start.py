"""The bench's ``cold_start`` part: the first run a new user pays, commands in fresh
processes with an empty numba cache, then warm."""

from __future__ import annotations

import os
import shutil
import site
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["bench_cold_start"]

#: The folder holding this ``scara_mj`` (a checkout's root, or a site-packages folder).
_ROOT = Path(__file__).resolve().parents[3]

#: The Python API's first call, as the README's short tour makes it.
_API_CODE = "import scara_mj; scara_mj.run(scara_mj.load_scenario(scara_mj.scenario_path('paper_path')))"

#: The command line as a child process runs it (``scara-mj`` is that module's entry point).
_CLI = [sys.executable, "-m", "scara_mj.apps.cli"]

#: Of the line the package prints when numba compiles (not loads) one of its kernels.
_COMPILING = "compiling the numba kernels"


def _run_timed(argv: list[str], env: dict, cwd: Path, timeout: float = 1800.0) -> dict:
    """One child process, timed from outside.

    Parameters
    ----------
    argv : list of str
        The command.
    env : dict
        Its environment.
    cwd : Path
        Its working folder.
    timeout : float
        Seconds before it is killed (a failure).

    Returns
    -------
    dict
        ``wall_s`` (``time.perf_counter`` around ``subprocess.run``), ``returncode``,
        ``said_compiling`` (the package announced a compilation on stderr) and, for a
        failure, ``error`` (the last line of its stderr).
    """
    t0 = time.perf_counter()
    try:
        r = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
        code, err = r.returncode, r.stderr
    except subprocess.TimeoutExpired as e:
        got = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        code, err = -1, f"{got}\ntimed out after {timeout:.0f} s"
    out: dict[str, Any] = {"wall_s": time.perf_counter() - t0, "returncode": code, "said_compiling": _COMPILING in err}
    if code != 0:
        lines = [x.strip() for x in err.splitlines() if x.strip()]
        out["error"] = lines[-1] if lines else f"exit {code}, nothing on stderr"
    return out


def _cold_then_warm(argv: list[str], env: dict, cwd: Path, warm: int = 2) -> dict:
    """``argv`` once in ``env``'s (empty) numba cache, then ``warm`` times with the cache it filled.

    Returns
    -------
    dict
        ``cold_s``, ``warm_s`` (a list), ``ratio_cold_over_warm`` (cold over the median of
        the warm runs that succeeded; None if the cold one failed or no warm one succeeded),
        ``said_compiling`` (cold first) and, if any failed, ``errors`` (run -> the last line
        of its stderr).
    """
    runs = [_run_timed(argv, env, cwd) for _ in range(1 + warm)]
    names = ["cold"] + [f"warm {i + 1}" for i in range(warm)]
    ok = [r["wall_s"] for r in runs[1:] if r["returncode"] == 0]
    cold_ok = runs[0]["returncode"] == 0
    res: dict[str, Any] = {
        "cold_s": runs[0]["wall_s"],
        "warm_s": [r["wall_s"] for r in runs[1:]],
        "ratio_cold_over_warm": runs[0]["wall_s"] / statistics.median(ok) if ok and cold_ok else None,
        "said_compiling": [r["said_compiling"] for r in runs],
    }
    errors = {name: r["error"] for name, r in zip(names, runs) if r["returncode"] != 0}
    if errors:
        res["errors"] = errors
    return res


def _child_env() -> dict:
    """This environment, with the folder this ``scara_mj`` was imported from first on
    ``PYTHONPATH`` (a checkout run as ``python -m`` from its folder is found by the working
    folder, which the children do not share), unless it is a site-packages folder already."""
    root = str(_ROOT)
    sites = {str(Path(p).resolve()) for p in [*site.getsitepackages(), site.getusersitepackages()]}
    path = os.environ.get("PYTHONPATH")
    if root not in sites:
        path = os.pathsep.join(p for p in (root, path) if p)
    return {**os.environ, "PYTHONPATH": path} if path else dict(os.environ)


def _fresh_cache(tmp: Path, name: str, base: dict) -> tuple[dict, bool]:
    """A new numba cache folder under ``tmp``: the environment for it, and whether it is empty."""
    d = tmp / f"numba_cache_{name}"
    d.mkdir()
    return {**base, "NUMBA_CACHE_DIR": str(d)}, not any(d.iterdir())


def _plugin_first_run(tmp: Path, env: dict) -> dict:
    """The example plug-in's scenario (its compiled ``PluginLaw`` kernel) in ``env``'s numba
    cache, which holds the package's kernels already: first (the plug-in compiles), then warm.

    The example is installed as its README says (``pip install``: its controller and trajectory
    type are entry points), from a copy, into a folder under ``tmp`` put on ``PYTHONPATH``.

    Returns
    -------
    dict
        ``command``, ``first_s``, ``warm_s``, ``first_minus_warm_s`` (None if one failed),
        ``said_compiling`` and, for failures, ``errors``; or ``skipped`` (no example beside
        the package: a checkout only) or ``error`` (its install failed).
    """
    example = _ROOT / "examples" / "scara_mj_plugin_example"
    if not (example / "pyproject.toml").is_file():
        return {"skipped": "no examples/scara_mj_plugin_example beside the package (a checkout has it)"}
    src, target = tmp / "plugin_src", tmp / "plugin_site"
    shutil.copytree(example, src, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    pip = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
    inst = _run_timed([*pip, "--target", str(target), str(src)], env, tmp, timeout=600.0)
    if inst["returncode"] != 0:
        return {"error": f"pip install of the example failed: {inst['error']}"}
    env = {**env, "PYTHONPATH": os.pathsep.join(p for p in (str(target), env.get("PYTHONPATH")) if p)}
    scen = src / "scenarios" / "feedforward_circle.toml"
    argv = [*_CLI, "simulate", str(scen), "--out", str(tmp / "plugin"), "--no-progress"]
    r = _cold_then_warm(argv, env, tmp, warm=1)
    ok = r["ratio_cold_over_warm"] is not None
    res = {
        "command": "scara-mj simulate examples/scara_mj_plugin_example/scenarios/feedforward_circle.toml"
        " --out <tmp>/plugin --no-progress (the example pip-installed into <tmp>, on PYTHONPATH)",
        "first_s": r["cold_s"],
        "warm_s": r["warm_s"][0],
        "first_minus_warm_s": r["cold_s"] - r["warm_s"][0] if ok else None,
        "said_compiling": r["said_compiling"],
    }
    if "errors" in r:
        res["errors"] = {k.replace("cold", "first"): v for k, v in r["errors"].items()}
    return res


def bench_cold_start(quick: bool = False) -> dict:
    """The first-run cost a new user pays: commands in fresh processes, each first with an
    empty numba cache (``NUMBA_CACHE_DIR``, folders under a temporary one removed at the
    end), then warm with the cache it filled, as ratios cold / warm of wall times.

    Parameters
    ----------
    quick : bool
        Skip the demo (the longest of them).

    Returns
    -------
    dict
        ``simulate`` (``scara-mj simulate paper_path``), ``python_api`` (``run`` of it from
        Python), ``demo`` (``scara-mj demo`` rendering, figures skipped; or ``skipped``), each
        with ``cold_s``, ``warm_s``, ``ratio_cold_over_warm`` (see :func:`_cold_then_warm`);
        ``plugin`` (the example plug-in's first run with the package's kernels cached, see
        :func:`_plugin_first_run`); ``commands``; ``numba_cache_dir_was_empty`` (every cold
        run's); ``cpu_count``; ``loadavg_before`` and ``loadavg_after`` (1, 5, 15 min).
    """
    load0 = list(os.getloadavg())
    base = _child_env()
    res: dict[str, Any] = {"cpu_count": os.cpu_count(), "loadavg_before": load0}
    empty = []
    with tempfile.TemporaryDirectory(prefix="scara_cold_") as t:
        tmp = Path(t)
        sim = ["simulate", "paper_path", "--out", "<tmp>/a", "--no-progress"]
        demo = ["demo", "--no-progress", "--no-figures", "--profile", "fast", "--out", "<tmp>/demo"]
        res["commands"] = {
            "simulate": "scara-mj " + " ".join(sim),
            "python_api": f'python -c "{_API_CODE}"',
            "demo": "scara-mj " + " ".join(demo),
        }

        def argv(args):
            return [*_CLI, *(a.replace("<tmp>", t) for a in args)]

        env, was_empty = _fresh_cache(tmp, "cli", base)
        empty.append(was_empty)
        res["simulate"] = _cold_then_warm(argv(sim), env, tmp)
        res["plugin"] = _plugin_first_run(tmp, env)  # in the cache the simulate runs filled
        res["commands"]["plugin"] = res["plugin"].get("command")
        env_api, was_empty = _fresh_cache(tmp, "api", base)
        empty.append(was_empty)
        res["python_api"] = _cold_then_warm([sys.executable, "-c", _API_CODE], env_api, tmp)
        if quick:
            res["demo"] = {"skipped": "quick"}
        else:
            env_demo, was_empty = _fresh_cache(tmp, "demo", base)
            empty.append(was_empty)
            res["demo"] = _cold_then_warm(argv(demo), env_demo, tmp)
    res["numba_cache_dir_was_empty"] = all(empty)
    res["loadavg_after"] = list(os.getloadavg())
    return res
