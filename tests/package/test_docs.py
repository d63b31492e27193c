"""The documentation cannot rot: every Python example of the README and the site runs, every
relative link resolves, no page points outside the repository except to the public docs of
our dependencies, and the generated references (CLI, scenario schema) list everything the
code accepts. (The tutorials are executed by the site's build, ``.ci/run``.)"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "CONTRIBUTING.md", *(ROOT / "docs").rglob("*.md")])
PAGES = [p for p in PAGES if "_build" not in p.parts and "auto_tutorials" not in p.parts]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
LINK = re.compile(r"(?<!\!)\[[^\]]*\]\(([^)\s]+)\)|\!\[[^\]]*\]\(([^)\s]+)\)")

#: Hosts a page may link to: the public documentation of the dependencies (and the paper's
#: subject, MuJoCo itself).
ALLOWED_HOSTS = {
    "mujoco.org",
    "mujoco.readthedocs.io",
    "gymnasium.farama.org",
    "numpy.org",
    "docs.scipy.org",
    "matplotlib.org",
    "numba.readthedocs.io",
    "python-control.readthedocs.io",
    "docs.dask.org",
    "hungpham2511.github.io",
    "github.com/hungpham2511/toppra",
    "github.com/google-deepmind/mujoco",
    "www.sphinx-doc.org",
    "docs.python.org",
}


def _rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


def _slug(heading: str) -> str:
    # GitHub's and MyST's anchor rule (myst_heading_anchors): lower case, punctuation dropped,
    # spaces to hyphens.
    text = re.sub(r"[`*_]|\{[a-z]+\}", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", text, re.M)}


def _links(page: Path):
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M)
    for m in LINK.finditer(text):
        yield m.group(1) or m.group(2)


@pytest.mark.parametrize("page", [p for p in PAGES if FENCE.search(p.read_text())], ids=_rel)
def test_every_python_example_runs_as_printed(page, tmp_path, monkeypatch):
    # A page's blocks run in order in one namespace (a later block may use an earlier one's
    # names), in a scratch folder, as a reader pasting them would.
    code = "\n".join(FENCE.findall(page.read_text()))
    for module in re.findall(r"^(?:import|from) (\w+)", code, re.M):
        if module not in sys.modules and importlib.util.find_spec(module) is None:
            pytest.skip(f"{_rel(page)} needs {module}, not installed")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    exec(compile(code, _rel(page), "exec"), {"__name__": "__docs__"})


def _requirement_names(reqs) -> set[str]:
    return {re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.\-]+", r).group(0)).lower() for r in reqs}


def test_the_docs_extra_installs_what_the_pages_examples_import():
    # pip install ".[docs]" must be enough to run every Python example of the pages (the test
    # above skips one whose import is missing: it would not notice).
    import tomllib
    from importlib.metadata import packages_distributions

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    installed = _requirement_names(project["dependencies"]) | _requirement_names(
        project["optional-dependencies"]["docs"]
    )
    dists = packages_distributions()
    missing = {}
    for page in PAGES:
        code = "\n".join(FENCE.findall(page.read_text()))
        for module in set(re.findall(r"^\s*(?:import|from) (\w+)", code, re.M)):
            if module in sys.stdlib_module_names or module == "scara_mj":
                continue
            names = _requirement_names(dists.get(module, [module]))
            if not names & installed:
                missing.setdefault(_rel(page), []).append(module)
    assert not missing, f"imported by the pages' examples but not installed by the docs extra: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page):
    broken = []
    for target in _links(page):
        if urlparse(target).scheme:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            if not (path.startswith("auto_tutorials/") or "/auto_tutorials/" in path):  # built by the site
                broken.append(target)
            continue
        if not dest.resolve().is_relative_to(ROOT):
            broken.append(f"{target} (outside the repository)")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target} (no heading #{anchor})")
    assert not broken, f"{_rel(page)}: broken links {broken}"


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_pages_point_only_at_dependency_docs(page):
    outside = []
    for url in re.findall(r"https?://[^\s)>\"'`]+", page.read_text()):
        u = urlparse(url)
        first = u.path.strip("/").split("/")[:2]
        if u.netloc not in ALLOWED_HOSTS and f"{u.netloc}/{'/'.join(first)}" not in ALLOWED_HOSTS:
            outside.append(url)
    assert not outside, f"{_rel(page)} points outside the repository: {outside}"
    assert "../shared" not in page.read_text(), f"{_rel(page)} points at files outside the repository"


def test_readme_is_a_front_door():
    # what it is, the picture, the two quickstart commands, a short tour, links into the site
    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) <= 10_000, f"README is {len(text.encode())} bytes; the site holds the rest"
    assert "## Quickstart" in text and "docs/index.md" in text and "renders/preview.gif" in text


def _docs_ext():
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import scara_docs
    finally:
        sys.path.pop(0)
    return scara_docs


def _page(rel: str) -> str:
    return (ROOT / "docs" / rel).read_text()


def test_the_cli_reference_lists_every_command_and_option():
    # in the page as committed: what a reader of the repository sees
    from scara_mj.apps import cli

    text = _page("guide/cli.md")
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        assert f"## `scara-mj {name}`" in text, name
        for a in sp._actions:
            for opt in [] if a.dest == "help" else a.option_strings:
                assert f"`{opt}" in text or f", {opt}" in text, f"scara-mj {name} {opt} missing from the CLI page"


def test_the_scenario_reference_lists_every_key():
    from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
    from scara_mj.sim.scenario import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS
    from scara_mj.sim.worlds import WORLDS
    from scara_mj.studies.sweep import SWEEP_FIELDS

    text = _page("guide/scenarios.md")
    keys = [*TOP_FIELDS, *CONTROLLER_FIELDS, *SIM_FIELDS]
    keys += [k for cls in WORLDS.values() for k in cls.keys]
    keys += [k for t in TRAJECTORY_TYPES.values() for k in t.keys]
    missing = [k for k in keys if f"| `{k}` |" not in text]
    assert not missing, f"scenario keys missing from the page: {missing}"
    for name in [*WORLDS, *TRAJECTORY_TYPES]:
        assert f'type = "{name}"' in text, name
    # every parameter with its meaning and unit, from ScaraParams' docstring
    import dataclasses

    from scara_mj.model.params import ScaraParams

    meaning = _docs_ext()._attribute_docs(ScaraParams)
    for f in dataclasses.fields(ScaraParams):
        if f.name != "name":
            assert f"| `{f.name}` |" in text and meaning.get(f.name), f"[params] {f.name}: no meaning in the page"
    sweep = _page("guide/sweeps.md")
    assert all(f"| `{k}` |" in sweep for k in SWEEP_FIELDS)


#: The pages holding generated blocks, and the blocks each holds.
GENERATED_PAGES = {
    "guide/cli.md": ["scara-cli"],
    "guide/scenarios.md": ["scara-schema scenario"],
    "guide/sweeps.md": ["scara-schema sweep"],
}


@pytest.mark.parametrize("rel", sorted(GENERATED_PAGES))
def test_the_generated_references_are_committed_and_up_to_date(rel):
    # Read in the repository (on GitHub) the page shows its tables, not an empty directive;
    # and they are what the code says today.
    ext = _docs_ext()
    text = _page(rel)
    assert "```{scara-" not in text, f"docs/{rel}: a directive that is empty outside Sphinx"
    names = [m.group("name") for m in ext._BLOCK.finditer(text)]
    assert names == GENERATED_PAGES[rel], names
    _, stale = ext.refresh(text)
    assert not stale, f"docs/{rel}: {stale} out of date: run python docs/_ext/scara_docs.py --write"
    assert sorted(n for ns in GENERATED_PAGES.values() for n in ns) == sorted(ext.GENERATED)


@pytest.mark.parametrize("which", ["cli", "scenario", "sweep"])
def test_the_generated_references_are_markdown_tables(which):
    # Parsed as GitHub and MyST parse Markdown (CommonMark with tables): one table per table
    # made, every row with its cells, and no raw HTML (a "<DIR>" would vanish as a tag).
    from markdown_it import MarkdownIt

    ext = _docs_ext()
    if which == "cli":
        lines, tables = ext.cli_md(), [s["rows"] for s in ext.cli_sections() if s["rows"]]
    else:
        lines, tables = ext.schema_md(which), [t[2] for t in ext.schema_tables(which) if not isinstance(t, str)]
    tokens = MarkdownIt("commonmark").enable("table").parse("\n".join(lines))
    assert sum(t.type == "table_open" for t in tokens) == len(tables) > 0
    assert sum(t.type == "tr_open" for t in tokens) == sum(len(rows) + 1 for rows in tables)
    assert not [t for t in tokens if t.type in ("html_inline", "html_block")]


def test_a_stale_generated_block_fails_the_sites_build(tmp_path):
    # The build checks the committed blocks: a stale one is a warning (an error under -W)
    # naming the command that rewrites it, and the page is built with the fresh tables.
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    from sphinx.cmd.build import build_main

    ext = _docs_ext()
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(ROOT / 'docs' / '_ext')!r})\nextensions = ['myst_parser', 'scara_docs']\n"
    )
    begin = ext.BEGIN.format(name="scara-schema sweep")
    (src / "index.md").write_text(f"# page\n\n{begin}\nold text\n<!-- END generated: scara-schema sweep -->\n")
    warnings = tmp_path / "warnings.txt"
    code = build_main(["-W", "-q", "-w", str(warnings), "-b", "html", str(src), str(tmp_path / "html")])
    assert code != 0
    assert "generated block 'scara-schema sweep' is out of date: run python docs/_ext/scara_docs.py --write" in (
        warnings.read_text()
    )
    code = build_main(["-q", "-b", "html", str(src), str(tmp_path / "html2")])
    page = (tmp_path / "html2" / "index.html").read_text()
    assert code == 0 and page.count("<table") == 2 and "old text" not in page


def test_an_unknown_schema_is_refused_by_name():
    with pytest.raises(ValueError, match=r"which = 'senario'; choose 'scenario' or 'sweep'"):
        _docs_ext().schema_tables("senario")


def test_the_source_pages_link_back_to_anchors_that_exist(tmp_path):
    # A module re-exporting another's function in its __all__, both documented, the
    # re-exporting one first (as scara_mj.sim.core does with scara_mj.sim.rates.check_rates):
    # Sphinx's viewcode then wrote the source page's "[docs]" links with the first page's
    # module name, to anchors that do not exist. The build itself now checks every anchor.
    pytest.importorskip("sphinx")
    from sphinx.cmd.build import build_main

    ext = _docs_ext()
    pkg = tmp_path / "pkg_viewcode_probe"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "home.py").write_text('__all__ = ["f"]\n\n\ndef f():\n    """Home."""\n')
    (pkg / "front.py").write_text('from .home import f\n\n__all__ = ["f", "g"]\n\n\ndef g():\n    """Front."""\n')
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(ROOT / 'docs' / '_ext')!r})\nsys.path.insert(0, {str(tmp_path)!r})\n"
        "extensions = ['sphinx.ext.autodoc', 'sphinx.ext.viewcode', 'scara_docs']\n"
        "autodoc_default_options = {'members': True}\n"
    )
    (src / "index.rst").write_text("Probe\n=====\n\n.. toctree::\n\n   a_front\n   b_home\n")
    (src / "a_front.rst").write_text("Front\n=====\n\n.. automodule:: pkg_viewcode_probe.front\n")
    (src / "b_home.rst").write_text("Home\n====\n\n.. automodule:: pkg_viewcode_probe.home\n")
    out = tmp_path / "html"
    try:
        code = build_main(["-W", "-q", "-b", "html", str(src), str(out)])
    finally:
        for name in [m for m in sys.modules if m.startswith("pkg_viewcode_probe")]:
            del sys.modules[name]
    assert code == 0
    source = (out / "_modules" / "pkg_viewcode_probe" / "home.html").read_text()
    assert 'href="../../b_home.html#pkg_viewcode_probe.home.f"' in source
    assert ext.broken_anchors(out) == []
    # and the check sees a broken one
    (out / "b_home.html").write_text((out / "b_home.html").read_text() + '<a href="a_front.html#nowhere">x</a>')
    assert ext.broken_anchors(out) == ["b_home.html: a_front.html#nowhere"]


def test_tutorial_4_plots_the_speed_and_the_force_it_promises():
    # "speed and force per joint along the plan": its figure block, run alone, draws both for
    # each joint, the force within the 80 % of the limit the plan may use (1e-6 relative).
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    text = (ROOT / "docs" / "tutorials" / "plot_4_standard_cycle.py").read_text()
    block = next(b for b in text.split("# %%\n") if "speed and force per joint" in b)
    scope: dict = {"__name__": "__tutorial__"}
    exec(compile(block, "plot_4_standard_cycle.py", "exec"), scope)
    titles = [a.get_title() for a in plt.gcf().axes]
    plt.close("all")
    for joint in ("theta1", "theta2", "d3"):
        assert any(t.startswith(f"{joint}: |speed|") for t in titles), titles
        assert any(t.startswith(f"{joint}: |force|") for t in titles), titles
    limit = 0.8 * scope["np"].asarray(scope["p"].force_limits)
    assert (abs(scope["tau"]).max(axis=0) <= limit * (1 + 1e-6)).all()
