"""Threads per job: torch's intra-op pool and every BLAS / OpenMP pool in the process, all from config ``torch_threads``.

Launchers reuse worker processes (joblib, submitit, Ray), so every job sets them again. numpy's BLAS matters as much
as torch's: on 2 shared cores OpenBLAS's own threads made the online updates' small matrix products 2-5 times slower
(benchmarks/online_balance.py: the balance update's p50 9.6 ms with them, 3.7 ms with one thread).

The solver libraries bring their own pools, loaded only when a solver first runs: CasADi's IPOPT links MUMPS to a
private OpenBLAS (``libcasadi-tp-openblas``) that ``threadpoolctl`` does not know by name, and that reads its thread
count from the environment when it loads. Left at 2 threads on 2 shared cores, it spun: a paper_cwc main solve spent
52.9 s in the kernel (``sys``) of 107 s, against 3.9 s of 89 s with one thread (IPOPT's timing statistics, same
problem). So :func:`set_threads` also sets the environment for the libraries loaded later, and registers that
OpenBLAS with ``threadpoolctl`` for the time it is loaded already.
"""

from __future__ import annotations

import os

THREAD_ENVIRONMENT = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
"""Environment variables that BLAS and OpenMP runtimes read when they load (after :func:`set_threads`)."""

PRIVATE_OPENBLAS_PREFIXES = ("libcasadi-tp-openblas",)
"""File-name prefixes of OpenBLAS builds that ``threadpoolctl`` does not recognise by itself."""

_registered = False


def _register_private_openblas() -> None:
    """Teach ``threadpoolctl`` the OpenBLAS builds of :data:`PRIVATE_OPENBLAS_PREFIXES` (once per process)."""
    global _registered
    if _registered:
        return
    import threadpoolctl  # deferred: see set_threads

    class PrivateOpenBLAS(threadpoolctl.OpenBLASController):
        filename_prefixes = PRIVATE_OPENBLAS_PREFIXES

    threadpoolctl.register(PrivateOpenBLAS)
    _registered = True


def set_threads(n: int) -> None:
    """Use ``n`` threads in torch, in every BLAS / OpenMP pool loaded now and in those loaded later, in this process."""
    import torch  # deferred: the framework's light paths (`swingopt --help`, config errors) do not load torch
    from threadpoolctl import threadpool_limits  # deferred with torch

    for var in THREAD_ENVIRONMENT:
        os.environ[var] = str(n)
    _register_private_openblas()
    torch.set_num_threads(n)
    threadpool_limits(n)
