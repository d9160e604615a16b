"""One BLAS thread for a run, over every BLAS library the run uses.

The products of a run are small: threaded OpenBLAS loses far more to waiting for a busy core
than it gains on them, and parallelism belongs to whole batches and worker processes instead.
One thread also fixes the order of every sum, so a run's numbers do not depend on the machine's
load. threadpoolctl limits only the libraries loaded when the limit is entered, and SciPy
carries its own OpenBLAS and is imported lazily (a batched run on the simple span's sine basis
needs none): a run that will use it imports it first.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits


def one_blas_thread(uses_scipy: bool):
    """The context of a run: BLAS on one thread, SciPy's too when ``uses_scipy``."""
    if uses_scipy:
        import scipy.linalg  # noqa: F401  (loaded here so that the limit covers its BLAS)
    return threadpool_limits(limits=1, user_api="blas")
