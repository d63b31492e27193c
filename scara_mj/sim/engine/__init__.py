"""The compiled engine: one declaration of a slot (:mod:`.layout`, unpacked by the generated
:mod:`._unpack`), one kernel advancing N slots (:mod:`.kernel`: parallel and serial), one
driver over N slots (:mod:`.stepper`), and the checks of whether a set-up can run compiled
(:mod:`.checks`). See ``docs/design.md`` ("The engine") for the map."""

from .checks import check_law_diagnostics, compiled_engine_blockers
from .kernel import BAD_COMMAND, BAD_STATE, DONE, KERNEL_RAISED, NEED_PYTHON, UNSTABLE, unstable_status
from .stepper import CHUNK, NO_EVENT, Stepper, first_step_at, max_threads, thread_count

__all__ = [
    "Stepper",
    "thread_count",
    "max_threads",
    "first_step_at",
    "CHUNK",
    "NO_EVENT",
    "compiled_engine_blockers",
    "check_law_diagnostics",
    "DONE",
    "NEED_PYTHON",
    "BAD_COMMAND",
    "BAD_STATE",
    "UNSTABLE",
    "KERNEL_RAISED",
    "unstable_status",
]
