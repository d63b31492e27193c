"""The scenario and sweep files shipped with the package (TOML data; see
:mod:`scara_mj.sim.scenario` and :mod:`scara_mj.studies.sweep`).

The one place that knows where they are: every command, study and benchmark finds a
shipped scenario through :func:`scenario_path` and a shipped sweep through :func:`sweep_path`
(package data: they are there in an installed package, not only in a checkout).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "SCENARIO_DIR",
    "SWEEP_DIR",
    "PAPER_SCENARIOS",
    "scenario_path",
    "shipped_scenarios",
    "resolve_scenario",
    "sweep_path",
    "shipped_sweeps",
    "resolve_sweep",
]

SCENARIO_DIR = Path(__file__).resolve().parent
#: The shipped sweep files (``scara-mj sweep NAME``).
SWEEP_DIR = SCENARIO_DIR / "sweeps"
#: The paper's two experiments: Fig. 5 (a fixed point) and Table 2 (the pi/6 quintic path).
PAPER_SCENARIOS = ("paper_fixed_point", "paper_path")


def _shipped_path(folder: Path, name: str, what: str) -> Path:
    stem = name[:-5] if name.endswith(".toml") else name
    path = folder / f"{stem}.toml"
    if not path.exists():
        raise ValueError(f"{what} {name!r}: not shipped; shipped: {', '.join(_shipped(folder))}")
    return path


def _shipped(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.toml"))


def _resolve(spec, folder: Path, what: str, listing: str) -> Path:
    """A file, or the name of one shipped in ``folder``: an existing path, or anything with a
    folder or a ``.toml`` suffix, is a file; a bare name must be shipped."""
    text = str(spec)
    p = Path(spec)
    if p.exists() or "/" in text or text.endswith(".toml"):
        return p
    if text in _shipped(folder):
        return folder / f"{text}.toml"
    raise ValueError(
        f"{what} {text!r}: no such file and no shipped {what} of that name; shipped: "
        f"{', '.join(_shipped(folder))}{listing}"
    )


def scenario_path(name: str) -> Path:
    """The shipped scenario ``name`` (with or without ``.toml``), e.g. ``"paper_path"``."""
    return _shipped_path(SCENARIO_DIR, name, "scenario")


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return _shipped(SCENARIO_DIR)


def resolve_scenario(spec) -> Path:
    """A scenario file, or the name of a shipped one (``"paper_path"``): an existing path, or
    anything with a folder or a ``.toml`` suffix, is a file; a bare name must be shipped."""
    return _resolve(spec, SCENARIO_DIR, "scenario", " (scara-mj list)")


def sweep_path(name: str) -> Path:
    """The shipped sweep ``name`` (with or without ``.toml``), e.g. ``"robustness_random"``.

    Parameters
    ----------
    name : str
        A shipped sweep's name (:func:`shipped_sweeps`).

    Returns
    -------
    Path
        Its file, inside the installed package.

    Raises
    ------
    ValueError
        When no sweep of that name is shipped (the message lists those that are).
    """
    return _shipped_path(SWEEP_DIR, name, "sweep")


def shipped_sweeps() -> list[str]:
    """Names of the shipped sweeps, sorted."""
    return _shipped(SWEEP_DIR)


def resolve_sweep(spec) -> Path:
    """A sweep file, or the name of a shipped one (``"payload_mismatch"``), by the rule of
    :func:`resolve_scenario`.

    Parameters
    ----------
    spec : str or Path
        A path, or a shipped sweep's name.

    Returns
    -------
    Path
        The file (not checked to exist when ``spec`` is a path: loading it says so).

    Raises
    ------
    ValueError
        A bare name that is neither a file nor a shipped sweep.
    """
    return _resolve(spec, SWEEP_DIR, "sweep", "")
