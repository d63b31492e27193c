"""``python -m scara_mj.sim.engine.generate --write | --check``: regenerate (or check) the
engine's unpack module from the slot layout (:func:`scara_mj.sim.engine.layout.main`). A module
of its own, which the engine package does not import, so that running it does not re-run a
module the package has already loaded."""

from __future__ import annotations

import sys

from .layout import main

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main(sys.argv[1:]))
