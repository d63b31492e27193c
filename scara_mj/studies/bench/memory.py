"""The bench's ``memory`` part: ``scara-mj demo`` in a child process, its wall time and peak RSS."""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time

__all__ = ["bench_memory"]


def bench_memory() -> dict:
    """The main job as a user runs it (``scara-mj demo``: simulation, video, GIF, figures,
    the paper's experiments) in a child process: wall time and peak RSS."""
    # The child reports its own high-water mark (Linux: VmHWM, of the program after exec).
    # getrusage's ru_maxrss of children would include the moment between fork and exec, when
    # the child still shares this (large) process's pages, several times the demo's own peak.
    code = (
        "import atexit, sys\n"
        "def _hwm():\n"
        "    try:\n"
        "        for line in open('/proc/self/status'):\n"
        "            if line.startswith('VmHWM:'):\n"
        "                print('VMHWM_KB', line.split()[1], flush=True)\n"
        "    except OSError:\n"
        "        pass\n"
        "atexit.register(_hwm)\n"
        "from scara_mj.apps.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-c", code, "demo", "--no-progress", "--out", tmp], capture_output=True, text=True
        )
        wall = time.perf_counter() - t0
    kb = [int(x.split()[1]) for x in r.stdout.splitlines() if x.startswith("VMHWM_KB ")]
    if kb:
        peak, how = kb[-1] / 1024.0, "VmHWM of the child"
    else:  # no /proc: the children's ru_maxrss (an upper bound, see above)
        peak, how = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0, "ru_maxrss of children"
    return {
        "command": "scara-mj demo",
        "exit_code": r.returncode,
        "peak_rss_MB": peak,
        "measured_as": how,
        "wall_s": wall,
    }
