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

ROOT = Path(__file__).resolve().parents[1]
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


def test_the_cli_reference_lists_every_command_and_option():
    from scara_mj.apps import cli

    text = "\n".join(_docs_ext().cli_rst())
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        assert f"``scara-mj {name}``" in text, name
        for a in sp._actions:
            for opt in [] if a.dest == "help" else a.option_strings:
                assert f"``{opt}" in text or f", {opt}" in text, f"scara-mj {name} {opt} missing from the CLI page"


def test_the_scenario_reference_lists_every_key():
    from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
    from scara_mj.sim.scenario import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS
    from scara_mj.sim.worlds import WORLDS
    from scara_mj.studies.sweep import SWEEP_FIELDS

    text = "\n".join(_docs_ext().schema_rst("scenario"))
    keys = [*TOP_FIELDS, *CONTROLLER_FIELDS, *SIM_FIELDS]
    keys += [k for cls in WORLDS.values() for k in cls.keys]
    keys += [k for t in TRAJECTORY_TYPES.values() for k in t.keys]
    missing = [k for k in keys if f"``{k}``" not in text]
    assert not missing, f"scenario keys missing from the generated page: {missing}"
    for name in [*WORLDS, *TRAJECTORY_TYPES]:
        assert f'type = "{name}"' in text, name
    # every parameter with its meaning and unit, from ScaraParams' docstring
    import dataclasses

    from scara_mj.model.params import ScaraParams

    meaning = _docs_ext()._attribute_docs(ScaraParams)
    for f in dataclasses.fields(ScaraParams):
        if f.name != "name":
            assert f"``{f.name}``" in text and meaning.get(f.name), f"[params] {f.name}: no meaning in the page"
    sweep = "\n".join(_docs_ext().schema_rst("sweep"))
    assert all(f"``{k}``" in sweep for k in SWEEP_FIELDS)


@pytest.mark.parametrize("which", ["cli", "scenario", "sweep"])
def test_the_generated_references_are_valid_rst_tables(which):
    # The directives' lines are parsed as reStructuredText: each list-table must come out a
    # table, with no problem reported (a Markdown parse would have shown them as plain text).
    from docutils import nodes
    from docutils.core import publish_doctree
    from docutils.parsers.rst import roles

    for role in ("mod", "class", "func", "meth", "attr", "data", "doc", "ref"):  # Sphinx's, resolved there
        roles.register_generic_role(role, nodes.literal)
    ext = _docs_ext()
    lines = ext.cli_rst() if which == "cli" else ext.schema_rst(which)
    tree = publish_doctree("\n".join(lines), settings_overrides={"report_level": 5, "halt_level": 5})
    problems = [m.astext() for m in tree.findall(nodes.system_message) if m["level"] >= 2]
    assert not problems, problems[:3]
    assert len(list(tree.findall(nodes.table))) == sum(ln.startswith(".. list-table::") for ln in lines) > 0


def test_the_directives_make_tables_in_a_markdown_page(tmp_path):
    # The guide's pages are MyST Markdown: the directives must still produce real tables there
    # (a nested parse in Markdown would show the RST as text, and Sphinx -W would not notice).
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    from sphinx.cmd.build import build_main

    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(ROOT / 'docs' / '_ext')!r})\nextensions = ['myst_parser', 'scara_docs']\n"
    )
    (src / "index.md").write_text("# page\n\n```{scara-cli}\n```\n\n```{scara-schema} sweep\n```\n")
    out = tmp_path / "html"
    assert build_main(["-W", "-q", "-b", "html", str(src), str(out)]) == 0
    page = (out / "index.html").read_text()
    assert page.count("<table") >= 10 and ".. list-table::" not in page


def test_an_unknown_schema_is_refused_by_name():
    with pytest.raises(ValueError, match=r"which = 'senario'; choose 'scenario' or 'sweep'"):
        _docs_ext().schema_rst("senario")
