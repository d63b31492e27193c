"""The scenario files shipped with the package (TOML data; see :mod:`scara_mj.sim.scenario`).

The one place that knows where they are: every command, study and benchmark finds a
shipped scenario through :func:`scenario_path`.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["SCENARIO_DIR", "PAPER_SCENARIOS", "scenario_path", "shipped_scenarios", "resolve_scenario"]

SCENARIO_DIR = Path(__file__).resolve().parent
#: The paper's two experiments: Fig. 5 (a fixed point) and Table 2 (the pi/6 quintic path).
PAPER_SCENARIOS = ("paper_fixed_point", "paper_path")


def scenario_path(name: str) -> Path:
    """The shipped scenario ``name`` (with or without ``.toml``), e.g. ``"paper_path"``."""
    stem = name[:-5] if name.endswith(".toml") else name
    path = SCENARIO_DIR / f"{stem}.toml"
    if not path.exists():
        raise ValueError(f"scenario {name!r}: not shipped; shipped: {', '.join(shipped_scenarios())}")
    return path


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve_scenario(spec) -> Path:
    """A scenario file, or the name of a shipped one (``"paper_path"``): an existing path, or
    anything with a folder or a ``.toml`` suffix, is a file; a bare name must be shipped."""
    text = str(spec)
    p = Path(spec)
    if p.exists() or "/" in text or text.endswith(".toml"):
        return p
    if text in shipped_scenarios():
        return SCENARIO_DIR / f"{text}.toml"
    raise ValueError(
        f"scenario {text!r}: no such file and no shipped scenario of that name; shipped: "
        f"{', '.join(shipped_scenarios())} (scara-mj list)"
    )
