"""BLAS is limited to one thread only inside the package's scoped block (scara_mj._blas),
read back through threadpoolctl's own report of the loaded libraries."""

import numpy as np
import scipy.linalg  # noqa: F401  (scipy's own BLAS loaded too, as in a run)
from threadpoolctl import threadpool_info, threadpool_limits

from scara_mj._blas import single_threaded_blas


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_blas_is_single_threaded_inside_and_the_callers_setting_is_back_after():
    np.ones((4, 4)) @ np.ones((4, 4))  # BLAS loaded and used
    with threadpool_limits(2, user_api="blas"):  # the caller's own setting
        before = _blas_threads()
        assert before and all(n == 2 for n in before)
        with single_threaded_blas():
            assert all(n == 1 for n in _blas_threads())
        assert _blas_threads() == before
