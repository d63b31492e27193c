"""Sphinx directives that write pages from the code, so the pages cannot drift from it:

- ``scara-schema``: the keys of a file type, from its schema (:mod:`scara_mj.schema`): the
  scenario's tables, every registered world and trajectory type, the sweep file;
- ``scara-cli``: every command of ``scara-mj`` with its options, from the argument parsers;
- ``scara-api``: the names ``scara_mj`` exports, each linked to where it is documented.

And the pieces of the tutorials' build: a scraper that embeds the GIFs a tutorial writes.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from docutils.parsers.rst import Directive

#: Where a tutorial writes a GIF to have it shown inline (the scraper moves it into the gallery).
MEDIA = Path(tempfile.gettempdir()) / "scara_mj_docs_media"


def _table(title: str, rows, header=("key", "kind", "required / default", "unit", "meaning")) -> list[str]:
    def cell(x):
        text = str(x).replace("\n", " ").replace("|", "/")
        return text if text else " "

    out = [f".. list-table:: {title}", "   :header-rows: 1", "   :widths: 18 26 16 12 40", ""]
    out.append("   * - " + "\n     - ".join(header))
    for r in rows:
        out.append("   * - " + "\n     - ".join(f"``{cell(r[0])}``" if i == 0 else cell(x) for i, x in enumerate(r)))
    out.append("")
    return out


def schema_rst(which: str) -> list[str]:
    """The RST of the schema tables of ``which`` ("scenario" or "sweep")."""
    from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
    from scara_mj.model.params import ScaraParams
    from scara_mj.schema import table_doc
    from scara_mj.sim.scenario import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS
    from scara_mj.sim.worlds import WORLDS

    lines: list[str] = []
    if which == "sweep":
        from scara_mj.studies.sweep import SAMPLE_PARAMETERS, SWEEP_FIELDS

        lines += _table("the top level of a sweep file", table_doc(SWEEP_FIELDS))
        lines += _table(
            "[parameters]: what a sweep can vary",
            [(k, v, "", "", "") for k, v in SAMPLE_PARAMETERS.items()],
            header=("parameter", "kind", " ", " ", " "),
        )
        return lines
    lines += _table("the top level", table_doc(TOP_FIELDS))
    import dataclasses

    rows = [
        (
            f.name,
            type(f.default).__name__ if not isinstance(f.default, tuple) else "list",
            f"default {f.default!r}",
            "",
            "",
        )
        for f in dataclasses.fields(ScaraParams)
        if f.name != "name"
    ]
    lines += _table(
        '[params]: a preset (preset = "paper", "thin_rod", "realistic", "industrial") and any '
        "of these fields (the paper preset's values shown)",
        [("preset", "str", "default 'paper'", "", ""), *rows],
    )
    lines += _table("[controller]", table_doc(CONTROLLER_FIELDS))
    lines += _table("[sim]", table_doc(SIM_FIELDS))
    for name, cls in WORLDS.items():
        if cls.keys:
            lines += _table(f'[world] type = "{name}": {cls.doc}', table_doc(cls.keys))
        else:
            lines += [f'``[world] type = "{name}"``: {cls.doc} It has no keys of its own.', ""]
    objs = __import__("scara_mj.sim.pickplace", fromlist=["OBJECT_KEYS"]).OBJECT_KEYS
    lines += _table("[[world.objects]] of pick_and_place", table_doc(objs))
    for name, t in TRAJECTORY_TYPES.items():
        lines += _table(f'[trajectory] type = "{name}": {t.doc}', table_doc(t.keys))
    return lines


def cli_rst() -> list[str]:
    """Every command of ``scara-mj`` with its help and options, from the parsers."""
    from scara_mj.apps.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    out: list[str] = []
    for name, sp in sub.choices.items():
        out += [f"``scara-mj {name}``", "-" * (len(name) + 13), "", helps.get(name, "") or "", ""]
        if sp.description:
            out += [sp.description, ""]
        out += [".. code-block:: text", ""]
        out += ["   " + ln for ln in sp.format_usage().rstrip().splitlines()]
        out.append("")
        rows = []
        formatter = sp.formatter_class(prog=sp.prog)
        for a in sp._actions:
            if a.dest == "help":
                continue
            opt = ", ".join(a.option_strings) or a.metavar or a.dest
            text = formatter._get_help_string(a) % {"default": a.default} if a.help else ""
            choices = f" (one of {', '.join(map(str, a.choices))})" if a.choices else ""
            rows.append((opt, (text or "") + choices))
        if not rows:
            out += ["No options.", ""]
            continue
        out += [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "", "   * - option", "     - meaning"]
        for opt, text in rows:
            out += [f"   * - ``{opt}``", f"     - {text.replace('|', '/') or ' '}"]
        out.append("")
    return out


def api_rst() -> list[str]:
    """The top-level names of ``scara_mj``, grouped by the module that defines each, linked."""
    import inspect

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
            out += [f"   * - :py:{role}:`~{module}.{name}`", f"     - {first.replace('|', '/')}"]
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


class SchemaDirective(_Generated):
    def lines(self):
        return schema_rst(self.arguments[0] if self.arguments else "scenario")


class ApiDirective(_Generated):
    def lines(self):
        return api_rst()


class CliDirective(_Generated):
    def lines(self):
        return cli_rst()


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


def reset_headless(gallery_conf, fname):
    """Before each tutorial: an empty media folder."""
    shutil.rmtree(MEDIA, ignore_errors=True)
    MEDIA.mkdir(parents=True, exist_ok=True)


def setup(app):
    app.add_directive("scara-schema", SchemaDirective)
    app.add_directive("scara-cli", CliDirective)
    app.add_directive("scara-api", ApiDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
