"""Sphinx directives that write pages from the code, so the pages cannot drift from it:

- ``scara-schema``: the keys of a file type, from its schema (:mod:`scara_mj.schema`): the
  scenario's tables, every registered world and trajectory type, the sweep file;
- ``scara-cli``: every command of ``scara-mj`` with its options, from the argument parsers;
- ``scara-api``: the names ``scara_mj`` exports, each linked to where it is documented.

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


def schema_rst(which: str) -> list[str]:
    """The RST of the schema tables of ``which`` ("scenario" or "sweep")."""
    if which not in ("scenario", "sweep"):
        raise ValueError(f"schema_rst: which = {which!r}; choose 'scenario' or 'sweep'")
    from scara_mj.control.controllers.registry import SETTING_KINDS
    from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
    from scara_mj.model.params import PRESETS, ScaraParams
    from scara_mj.schema import table_doc
    from scara_mj.sim.pickplace import OBJECT_KEYS
    from scara_mj.sim.scenario import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS
    from scara_mj.sim.worlds import WORLDS

    lines: list[str] = []
    if which == "sweep":
        from scara_mj.studies.sweep import SAMPLE_BOUNDS, SAMPLE_PARAMETERS, SWEEP_FIELDS

        lines += _table("the top level of a sweep file", table_doc(SWEEP_FIELDS))
        lines += _table(
            "[parameters]: what a sweep can vary (its values, low and high in the range shown)",
            [
                (k, f"{v} {SAMPLE_BOUNDS[k].text}" if k in SAMPLE_BOUNDS else v, "", "", "")
                for k, v in SAMPLE_PARAMETERS.items()
            ],
            header=("parameter", "kind", " ", " ", " "),
        )
        return lines
    lines += _table("the top level", table_doc(TOP_FIELDS))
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
    lines += _table(
        f"[params]: a preset (one of {names}) and any of these fields (the paper preset's values shown)",
        [("preset", "str", "default 'paper'", "", "the preset the other keys change"), *rows],
    )
    lines += _table("[controller]", table_doc(CONTROLLER_FIELDS))
    lines += _table(
        "[controller.settings]: the kinds a controller declares its settings as (settings_schema), "
        "a number kind optionally with bounds: 'number > 0', 'numbers3 >= 0', 'integer in [1, 100]'",
        list(SETTING_KINDS.items()),
        header=("kind", "a setting of it is"),
    )
    lines += _table("[sim]", table_doc(SIM_FIELDS))
    for name, cls in WORLDS.items():
        if cls.keys:
            lines += _table(f'[world] type = "{name}": {cls.doc}', table_doc(cls.keys))
        else:
            lines += [f'``[world] type = "{name}"``: {cls.doc} It has no keys of its own.', ""]
    lines += _table("[[world.objects]] of pick_and_place", table_doc(OBJECT_KEYS))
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
            out += [f"   * - ``{opt}``", f"     - {_bars(text) or ' '}"]
        out.append("")
    return out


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


class SchemaDirective(_Generated):
    def lines(self):
        which = self.arguments[0] if self.arguments else "scenario"
        if which not in ("scenario", "sweep"):
            raise self.error(f"scara-schema {which!r}: the argument is 'scenario' (the default) or 'sweep'")
        return schema_rst(which)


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


def clear_media(gallery_conf, fname):
    """Before each tutorial: an empty media folder."""
    shutil.rmtree(MEDIA, ignore_errors=True)
    MEDIA.mkdir(parents=True, exist_ok=True)


def setup(app):
    app.add_directive("scara-schema", SchemaDirective)
    app.add_directive("scara-cli", CliDirective)
    app.add_directive("scara-api", ApiDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
