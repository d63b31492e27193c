"""Comments and docstrings say why the code is as it is; what was measured (a timing, a
speed-up, a share of a step) goes to docs/guide/speed.md (or the guide page of the subject)
and to the body of the commit that measured it, where it is dated and can be measured again.
These tests read every comment and docstring of the package (tokenize and ast) and refuse a
measurement in one. The patterns are narrow on purpose: a unit in a Parameters section, a
default, a tolerance or a physical constant is not a measurement, and the second test holds
them to both sides of that line."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

import scara_mj

PKG = Path(scara_mj.__file__).resolve().parent

#: Files other work is rewriting while this test lands (the SDRE kernel being edited for its
#: compile time): their comments are listed in that work's hand-over, and the round that
#: merges it checks them here and removes the entry. Paths relative to the package.
IN_FLIGHT: tuple[str, ...] = ()

_NUM = r"\d+(?:\.\d+)?"
_TIME = rf"{_NUM}\s?(?:ns|us|µs|ms)\b"
_UNIT = r"(?:ns|us|µs|ms|s|x|%)"

#: A time next to a word that says it was observed ("measured here, 48 ms", "9.1 us ... took").
_OBSERVED = re.compile(r"\b(?:measured|took|takes|here)\b")
_NEAR = 60
#: What is refused on its own, by name (each a pattern that a reader of a comment would take
#: for a benchmark figure).
PATTERNS = {
    # "measured 115 ns", "measured: 1.02-1.22", "measured here, 48 ms"
    "measured, then a number": re.compile(r"\bmeasured\b[:,]?(?:\s+here[:,]?)?\s+~?\d"),
    # "21 -> 8 us", "4.6 -> 0.9 ms", "1540 -> 1420 us"
    "a before -> after figure": re.compile(rf"{_NUM}\s?{_UNIT}?\s?->\s?{_NUM}\s?{_UNIT}"),
    # "1.5x less", "2x faster", "3 times faster", "10.9x real time"
    "a speed-up": re.compile(
        rf"\b{_NUM}\s?(?:x|times)\s+(?:faster|slower|quicker|cheaper|less|more|fewer|real[- ]time)\b"
    ),
    # "about 11 us", "~1 us each", "took 11 s"
    "an approximate or observed time": re.compile(rf"(?:\babout|\broughly|~)\s?{_TIME}|\btook\s+{_NUM}\s?s\b"),
}


def _blocks(path: Path):
    """(first line, text) of every comment block (consecutive comment lines, one text) and
    every docstring or bare string statement; in the text each line's indentation and comment
    mark are dropped, so a line of the text is a line of the file."""
    src = path.read_text(encoding="utf-8")
    start, lines, last = 0, [], -2
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type != tokenize.COMMENT:
            continue
        row = tok.start[0]
        if row != last + 1 and lines:
            yield start, "\n".join(lines)
            lines = []
        if not lines:
            start = row
        lines.append(re.sub(r"^#:?\s?", "", tok.string))
        last = row
    if lines:
        yield start, "\n".join(lines)
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            yield node.lineno, re.sub(r"\n[ \t]+", "\n", node.value.value)


def measurements(text: str) -> list[tuple[int, str, str]]:
    """(offset, what, the words around it) of every measurement in ``text``."""
    hits = [(m.start(), m.end(), name) for name, pat in PATTERNS.items() for m in pat.finditer(text)]
    words = [m.span() for m in _OBSERVED.finditer(text)]
    for m in re.finditer(rf"{_TIME}|{_NUM}\s?%", text):
        if any(b >= m.start() - _NEAR and a <= m.end() + _NEAR for a, b in words):
            hits.append((m.start(), m.end(), "a time or share next to 'measured' / 'took' / 'here'"))
    return sorted((a, name, text[max(0, a - 30) : b + 30]) for a, b, name in hits)


def findings(root: Path, skip=IN_FLIGHT) -> list[str]:
    """``file:line: what: words`` for every measurement in a comment or docstring under
    ``root`` (a package folder), the files of ``skip`` left out."""
    out = []
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).as_posix()
        if any(rel == s or rel.startswith(s.rstrip("/") + "/") or rel == s + ".py" for s in skip):
            continue
        for line, text in _blocks(f):
            for offset, what, words in measurements(text):
                where = line + text.count("\n", 0, offset)
                out.append(f"{root.name}/{rel}:{where}: {what}: {' '.join(words.split())!r}")
    return out


def test_no_comment_or_docstring_states_a_measurement():
    found = findings(PKG)
    assert not found, (
        "measured numbers in comments or docstrings (say why instead; the number goes to "
        "docs/guide/speed.md or the subject's guide page, and to the commit body):\n" + "\n".join(found)
    )


#: Texts comments carried (the issue's examples and the ones moved to the guides with this
#: test): each must be found.
MEASURED = [
    "crosses a call (as an argument or inside a namedtuple): measured 115 ns to pass a",
    "skipping the type dispatch (measured 21 -> 8 us for :func:`run_rows`' 15 arguments, most",
    "stays in cache; measured 1.5x less per step than as many MjData of their own), with the",
    "OpenBLAS keeps its worker threads spinning for tens of ms after a call that woke them:\n"
    "measured here, 48 ms of a core burnt in the 50 ms after 64 of scipy's CARE solves (6 states;",
    "``ThreadpoolController.limit``, about 11 us to enter and leave), the previous limits",
    "MuJoCo's per-step timers (a clock read ~30 times a step, 29 % of it here) are off for",
    "squares cost less that way than as numpy operations on three numbers (~1 us each).",
    "starts): about 1 ms of a reset's 2.5 went to building it again",
    "residual there is this many times its RMS elsewhere (measured: 1.02-1.22 on logs of arms",
    "Fast-octree palettes: 0.2 s for a hundred 320x240 frames, where the default median-cut\n"
    "quantisation (imageio's) took 11 s here.",
    "time spent in each stage of the step). On this project's 2-core VM that was 2.6 of the\n"
    "9.1 us an ``mj_step`` of ``models/scara.xml`` took (29 %); with no timer the same physics,",
    "env reset 4.6 -> 0.9 ms",
    "the compiled loop runs 10.9x real time",
]

#: Units, defaults, tolerances and arithmetic that comments rightly state: none may be found.
NOT_MEASURED = [
    "dt : float\n    Physics step, s.",
    "One ``step`` is one control period of the scenario (1 ms for the shipped ones; the",
    "Control steps to compare, >= 1 (default 500: 0.5 s at 1 kHz).",
    "delay, so the delays sum to ``end_s - starts_s[0]`` within 5 ms (a constant delay of\n"
    "2/30 s would be cut to 60 ms and the GIF would run 10 % fast).",
    "2048 px shadow map, 4x multisampling). ``auto`` picks ``fast`` on a software GL renderer",
    "joint velocity held over h (i -> i_ss + (i - i_ss) exp(-h R / L)), and applies the",
    "Observation (float64): measured q (3) and qd (3) (with the scenario's sensor noise, drawn",
    "us a step over steps 2 .. steps + 1 of the seed-0 episodes.",
    "the first state; the median of 5 repeats, us a gain, and its Newton steps.",
    "a 1 s hold 1000 times).",
    "name -> its module (loaded on first access: importing the package stays light).",
    "waits a scheduler tick for its preempted thread, far longer than the step itself",
    "duration = 3.0           # s (default: the plan's end + 0.5 s; shorter than the plan: refused)",
    "Refuse a cycle count outside [2, 1000] (ISO 9283 asks for 30).",
]


@pytest.mark.parametrize("text", MEASURED)
def test_a_measurement_is_found(text):
    assert measurements(text), text


@pytest.mark.parametrize("text", NOT_MEASURED)
def test_a_unit_default_or_tolerance_is_not(text):
    assert not measurements(text), measurements(text)


def test_comments_and_docstrings_are_read_with_their_lines(tmp_path):
    # the scan itself: a measurement in a comment block and in a docstring is found at its
    # line, the same words in code or in a string that is no docstring are not
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text(
        '"""A module.\n\nIts second paragraph: measured 115 ns."""\n'
        "X = 'measured 115 ns'  # a plain comment\n"
        "# a comment block\n"
        "# whose second line took 11 s here\n"
        "def f():\n"
        '    """f, about 11 us a call."""\n'
    )
    (pkg / "skipped.py").write_text("# measured 115 ns\n")
    found = findings(pkg, skip=("skipped.py",))
    assert sorted({s.split(": ")[0] for s in found}) == ["pkg/m.py:3", "pkg/m.py:6", "pkg/m.py:8"], found


def test_every_in_flight_entry_still_names_a_file():
    # an entry outlives its reason once its file is gone and nothing took its name
    for entry in IN_FLIGHT:
        assert (PKG / entry).exists() or (PKG / f"{entry}.py").exists(), entry
