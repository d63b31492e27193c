"""Progress bars, as every long loop of the package shows them (the lowest layer: imports
nothing of the package)."""

from __future__ import annotations

__all__ = ["progress_bar"]


def progress_bar(total: int, *, unit: str, desc: str, initial: int = 0, leave: bool = False):
    """A tqdm bar on stderr, off when stderr is not a terminal (a log file or CI gets no
    carriage-return frames; ``disable=None`` is tqdm's own rule for that)."""
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit=unit, desc=desc, leave=leave, disable=None)
