"""The pages written from the code, so they cannot drift from it.

- The keys of a file type, from its schema (:mod:`scara_mj.schema`): the scenario's tables,
  every registered world and trajectory type, the sweep file (:func:`schema_md`);
- every command of ``scara-mj`` with its options, from the argument parsers (:func:`cli_md`).

Both are Markdown committed into the guide's pages between the markers of :data:`GENERATED`,
so a page reads the same in the repository as on the site. ``python docs/_ext/scara_docs.py
--write`` rewrites them; the site's build checks each (a stale one is a warning, an error under
``-W``, and the build shows the fresh text), and so does ``tests/package/test_docs.py``.

- ``scara-api`` (a directive of the RST API index): the names ``scara_mj`` exports, each
  linked to where it is documented.

And the pieces of the tutorials' build: a scraper that embeds the GIFs a tutorial writes.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import shutil
import tempfile
from pathlib import Path

from docutils.parsers.rst import Directive

#: Where a tutorial writes a GIF to have it shown inline (the scraper moves it into the gallery).
MEDIA = Path(tempfile.gettempdir()) / "scara_mj_docs_media"


def _bars(text: str) -> str:
    """``text`` with every ``|`` outside an inline literal escaped (RST would read ``|x|`` as a
    substitution); inside double backquotes it stays as written."""
    parts = re.split(r"(``.*?``)", text)
    return "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def _table(title: str, rows, header=("key", "kind", "required / default", "unit", "meaning")) -> list[str]:
    def cell(x):
        text = _bars(str(x).replace("\n", " "))
        return text if text else " "

    widths = "18 26 16 12 40" if len(header) == 5 else "20 80"
    out = [f".. list-table:: {title}", "   :header-rows: 1", f"   :widths: {widths}", ""]
    out.append("   * - " + "\n     - ".join(header))
    for r in rows:
        out.append("   * - " + "\n     - ".join(f"``{cell(r[0])}``" if i == 0 else cell(x) for i, x in enumerate(r)))
    out.append("")
    return out


def _attribute_docs(cls) -> dict[str, str]:
    """Field -> its text in the ``Attributes`` section of ``cls``'s NumPy-style docstring
    (the one place the parameters' meanings and units are written)."""
    doc = inspect.getdoc(cls) or ""
    section = doc.split("Attributes\n----------\n", 1)[1] if "Attributes\n----------\n" in doc else ""
    out: dict[str, str] = {}
    names: list[str] = []
    for line in section.splitlines():
        if line and not line.startswith(" "):
            if " : " not in line:
                break  # the next section
            names = [n.strip() for n in line.split(" : ", 1)[0].split(",")]
            out.update({n: "" for n in names})
        elif line.strip():
            for n in names:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


def _short(value) -> str:
    """A default as a reader wants it: 0.001875, not 0.0018750000000000001."""
    if isinstance(value, tuple):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return f"{value:.6g}" if isinstance(value, float) else repr(value)


#: One table of a generated reference: its title, its header and its rows (cells as text).
Table = tuple[str, tuple[str, ...], list[tuple]]
_KEY_HEADER = ("key", "kind", "required / default", "unit", "meaning")


def schema_tables(which: str) -> list[Table | str]:
    """The tables of the keys of ``which`` ("scenario" or "sweep"), from the schemas; a plain
    string is a paragraph (a world without keys)."""
    if which not in ("scenario", "sweep"):
        raise ValueError(f"schema_tables: which = {which!r}; choose 'scenario' or 'sweep'")
    from scara_mj.control.controllers.registry import SETTING_KINDS
    from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
    from scara_mj.model.params import PRESETS, ScaraParams
    from scara_mj.schema import table_doc
    from scara_mj.sim.scenario import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS
    from scara_mj.sim.worlds import WORLDS
    from scara_mj.sim.worlds.pickplace import OBJECT_KEYS

    if which == "sweep":
        from scara_mj.studies.sweep import SAMPLE_BOUNDS, SAMPLE_PARAMETERS, SWEEP_FIELDS

        return [
            ("the top level of a sweep file", _KEY_HEADER, table_doc(SWEEP_FIELDS)),
            (
                "[parameters]: what a sweep can vary (its values, low and high in the range shown)",
                ("parameter", "kind"),
                [
                    (k, f"{v} {SAMPLE_BOUNDS[k].text}" if k in SAMPLE_BOUNDS else v)
                    for k, v in SAMPLE_PARAMETERS.items()
                ],
            ),
        ]
    out: list[Table | str] = [("the top level", _KEY_HEADER, table_doc(TOP_FIELDS))]
    meaning = _attribute_docs(ScaraParams)
    rows = [
        (
            f.name,
            "list" if isinstance(f.default, tuple) else type(f.default).__name__,
            f"default {_short(f.default)}",
            "",
            meaning[f.name],
        )
        for f in dataclasses.fields(ScaraParams)
        if f.name != "name"
    ]
    names = ", ".join(f'"{n}"' for n in PRESETS)
    out.append(
        (
            f"[params]: a preset (one of {names}) and any of these fields (the paper preset's values shown)",
            _KEY_HEADER,
            [("preset", "str", "default 'paper'", "", "the preset the other keys change"), *rows],
        )
    )
    out.append(("[controller]", _KEY_HEADER, table_doc(CONTROLLER_FIELDS)))
    out.append(
        (
            "[controller.settings]: the kinds a controller declares its settings as (settings_schema), "
            "a number kind optionally with bounds: 'number > 0', 'numbers3 >= 0', 'integer in [1, 100]'",
            ("kind", "a setting of it is"),
            list(SETTING_KINDS.items()),
        )
    )
    out.append(("[sim]", _KEY_HEADER, table_doc(SIM_FIELDS)))
    for name, cls in WORLDS.items():
        if cls.keys:
            out.append((f'[world] type = "{name}": {cls.doc}', _KEY_HEADER, table_doc(cls.keys)))
        else:
            out.append(f'`[world] type = "{name}"`: {cls.doc} It has no keys of its own.')
    out.append(("[[world.objects]] of pick_and_place", _KEY_HEADER, table_doc(OBJECT_KEYS)))
    for name, t in TRAJECTORY_TYPES.items():
        out.append((f'[trajectory] type = "{name}": {t.doc}', _KEY_HEADER, table_doc(t.keys)))
    return out


def cli_sections() -> list[dict]:
    """Per command of ``scara-mj``, from the parsers: ``name``, ``help``, ``description``,
    ``usage`` (lines) and ``rows`` ((option, meaning) pairs)."""
    from scara_mj.apps.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = []
    for name, sp in sub.choices.items():
        rows = []
        # at a fixed width (what --help prints in an 80-column terminal), not the terminal's:
        # the committed text must not depend on where it was written
        formatter = sp.formatter_class(prog=sp.prog, width=78)
        formatter.add_usage(sp.usage, sp._actions, sp._mutually_exclusive_groups)
        usage = formatter.format_help().rstrip().splitlines()
        for a in sp._actions:
            if a.dest == "help" or a.help == argparse.SUPPRESS:  # help, or a spelling kept for old scripts
                continue
            opt = ", ".join(a.option_strings) or a.metavar or a.dest
            text = formatter._get_help_string(a) % {"default": a.default} if a.help else ""
            choices = f" (one of {', '.join(map(str, a.choices))})" if a.choices else ""
            rows.append((opt, (text or "") + choices))
        out.append(
            {
                "name": name,
                "help": helps.get(name, "") or "",
                "description": sp.description or "",
                "usage": usage,
                "rows": rows,
            }
        )
    return out


def _md_cell(x) -> str:
    """``x`` as the text of a Markdown table cell: one line, ``|`` escaped (also inside code,
    as GitHub's and MyST's table rules want), ``<`` escaped (not read as an HTML tag)."""
    text = " ".join(str(x).split())
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("<", "\\<")


def _md_table(header, rows, code_first: bool = True) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        cells = [_md_cell(c) for c in r]
        if code_first:
            cells[0] = f"`{cells[0]}`"
        lines.append("| " + " | ".join(c or " " for c in cells) + " |")
    return [*lines, ""]


def schema_md(which: str) -> list[str]:
    """The Markdown of :func:`schema_tables` (each table under its title in bold)."""
    out: list[str] = []
    for t in schema_tables(which):
        if isinstance(t, str):
            out += [_md_cell(t), ""]
            continue
        title, header, rows = t
        out += [f"**{_md_cell(title)}**", ""]
        out += _md_table(header, rows)
    return out


def cli_md() -> list[str]:
    """The Markdown of :func:`cli_sections`: a section per command, its usage and options."""
    out: list[str] = []
    for c in cli_sections():
        out += [f"## `scara-mj {c['name']}`", ""]
        for text in (c["help"], c["description"]):
            out += [_md_cell(text), ""] if text else []
        out += ["```text", *c["usage"], "```", ""]
        out += _md_table(("option", "meaning"), c["rows"]) if c["rows"] else ["No options.", ""]
    return out


#: The generated blocks: the name in a page's markers -> the function writing its lines.
GENERATED = {
    "scara-cli": cli_md,
    "scara-schema scenario": lambda: schema_md("scenario"),
    "scara-schema sweep": lambda: schema_md("sweep"),
}
_BLOCK = re.compile(
    r"(<!-- BEGIN generated: (?P<name>[\w -]+?) \(.*?\) -->\n)(?P<body>.*?)(<!-- END generated: (?P=name) -->)",
    re.S,
)
BEGIN = "<!-- BEGIN generated: {name} (python docs/_ext/scara_docs.py --write; do not edit by hand) -->"


def refresh(text: str) -> tuple[str, list[str]]:
    """``text`` (a page) with each generated block rewritten from the code, and the names of
    the blocks that were out of date. An unknown name in a marker is a ValueError."""
    stale: list[str] = []

    def sub(m):
        name = m.group("name")
        if name not in GENERATED:
            raise ValueError(f"generated block {name!r}: unknown; one of {', '.join(GENERATED)}")
        body = "\n".join(GENERATED[name]()).rstrip("\n") + "\n"
        if body != m.group("body"):
            stale.append(name)
        return m.group(1) + body + m.group(4)

    return _BLOCK.sub(sub, text), stale


def _pages() -> list[Path]:
    docs = Path(__file__).resolve().parents[1]
    return sorted(p for p in docs.rglob("*.md") if "_build" not in p.parts and "auto_tutorials" not in p.parts)


def _check_source(app, docname, source):
    """Sphinx ``source-read``: a stale generated block is a warning, and the page is built
    with the fresh text."""
    from sphinx.util import logging

    fresh, stale = refresh(source[0])
    for name in stale:
        logging.getLogger(__name__).warning(
            f"{docname}: the generated block {name!r} is out of date: run python docs/_ext/scara_docs.py --write"
        )
    source[0] = fresh


def main(argv=None) -> int:
    """``--write``: rewrite the generated blocks of every page; ``--check``: exit 1 naming the
    stale ones."""
    ap = argparse.ArgumentParser(description="the generated blocks of the documentation's pages")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="rewrite the stale blocks")
    group.add_argument("--check", action="store_true", help="only say which are stale (the default)")
    mode = "--write" if ap.parse_args(argv).write else "--check"
    stale_pages = []
    for page in _pages():
        text = page.read_text()
        fresh, stale = refresh(text)
        if stale:
            stale_pages.append(f"{page.name} ({', '.join(stale)})")
            if mode == "--write":
                page.write_text(fresh)
    verb = "rewrote" if mode == "--write" else "out of date:"
    print(f"{verb} {', '.join(stale_pages)}" if stale_pages else "every generated block is up to date")
    return 1 if stale_pages and mode == "--check" else 0


def api_rst() -> list[str]:
    """The top-level names of ``scara_mj``, grouped by the module that defines each, linked."""
    import scara_mj

    by_module: dict[str, list[str]] = {}
    for name in scara_mj.__all__:
        if name == "__version__":
            continue
        by_module.setdefault(scara_mj._API[name], []).append(name)
    out = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "", "   * - name", "     - what it is"]
    for module, names in by_module.items():
        mod = __import__(module, fromlist=["_"])
        for name in names:
            obj = getattr(mod, name)
            role = "class" if inspect.isclass(obj) else "func" if callable(obj) else "data"
            doc = inspect.getdoc(obj) if (inspect.isclass(obj) or callable(obj)) else None
            first = (doc or "").strip().split("\n\n")[0].replace("\n", " ")
            if not first:
                first = f"defined in :mod:`{module}`"
            out += [f"   * - :py:{role}:`~{module}.{name}`", f"     - {_bars(first)}"]
    out.append("")
    return out


class _Generated(Directive):
    has_content = False
    optional_arguments = 1

    def lines(self) -> list[str]:  # pragma: no cover - each directive says
        raise NotImplementedError

    def run(self):
        # Parsed as reStructuredText whatever the page's own markup (the pages are MyST
        # Markdown, whose nested parse would read these lines as Markdown).
        from docutils.parsers.rst import Parser
        from docutils.utils import new_document

        doc = new_document(self.state.document["source"], self.state.document.settings)
        doc.reporter = self.state.document.reporter  # its problems are Sphinx warnings (-W)
        Parser().parse("\n".join(self.lines()), doc)
        return list(doc.children)


class ApiDirective(_Generated):
    def lines(self):
        return api_rst()


def gif_scraper(block, block_vars, gallery_conf):
    """Embed the GIFs a tutorial block wrote into :data:`MEDIA` (sphinx-gallery scraper)."""
    from sphinx_gallery.scrapers import figure_rst

    if not MEDIA.exists():
        return ""
    names = []
    paths = block_vars["image_path_iterator"]
    for gif in sorted(MEDIA.glob("*.gif")):
        target = Path(next(paths)).with_suffix(".gif")
        shutil.move(str(gif), target)
        names.append(str(target))
    return figure_rst(names, gallery_conf["src_dir"]) if names else ""


def clear_media(gallery_conf, fname):
    """Before each tutorial: an empty media folder."""
    shutil.rmtree(MEDIA, ignore_errors=True)
    MEDIA.mkdir(parents=True, exist_ok=True)


_ID = re.compile(r"""\b(?:id|name)=["']([^"']+)["']""")
_HREF = re.compile(r"""\bhref=["']([^"']+)["']""")


def broken_anchors(html_dir: str | Path) -> list[str]:
    """The links of the built site (``html_dir``) to an anchor its page does not have:
    ``"page.html: href"`` for each, sorted (a link to a page outside the site is not checked).

    Parameters
    ----------
    html_dir : str or Path
        The output folder of an HTML build.

    Returns
    -------
    list of str
    """
    from html import unescape
    from urllib.parse import unquote, urlparse

    root = Path(html_dir).resolve()
    pages = {p.resolve(): p.read_text(errors="replace") for p in root.rglob("*.html")}
    ids = {p: {unescape(i) for i in _ID.findall(text)} for p, text in pages.items()}
    out = []
    for page, text in pages.items():
        for href in _HREF.findall(text):
            u = urlparse(unescape(href))
            if u.scheme or u.netloc or not u.fragment:
                continue
            target = (page.parent / unquote(u.path)).resolve() if u.path else page
            if target in ids and unquote(u.fragment) not in ids[target]:
                out.append(f"{page.relative_to(root)}: {href}")
    return sorted(out)


def _no_imported_viewcode(app, config):
    """Sphinx ``config-inited``: the source pages link back only from a name's own module.

    A name a module re-exports in its ``__all__`` (``scara_mj.sim.core.check_rates``, defined
    in ``scara_mj.sim.rates``) is documented twice; following it to its source, viewcode keeps
    the module name of the first page that documented any of the source module's names and
    writes every "[docs]" link of that source page with it (``rates.html#...core.check_rates``),
    which points nowhere."""
    config.viewcode_follow_imported_members = False


def _check_anchors(app, exception):
    """Sphinx ``build-finished``: each link of the built site to a missing anchor is a warning."""
    if exception is not None or app.builder.format != "html":
        return
    from sphinx.util import logging

    log = logging.getLogger(__name__)
    for link in broken_anchors(app.outdir):
        log.warning(f"a link to an anchor that does not exist: {link}")


def setup(app):
    app.add_directive("scara-api", ApiDirective)
    app.connect("source-read", _check_source)
    app.connect("config-inited", _no_imported_viewcode)
    app.connect("build-finished", _check_anchors)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


if __name__ == "__main__":
    raise SystemExit(main())
