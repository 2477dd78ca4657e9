"""Threads per job: torch's intra-op pool and numpy's BLAS, both from config ``torch_threads``.

Launchers reuse worker processes (joblib, submitit, Ray), so every job sets them again. numpy's BLAS matters as much
as torch's: on 2 shared cores OpenBLAS's own threads made the online updates' small matrix products 2-5 times slower
(benchmarks/online_balance.py: the balance update's p50 9.6 ms with them, 3.7 ms with one thread).
"""

from __future__ import annotations


def set_threads(n: int) -> None:
    """Use ``n`` threads in torch and in numpy's BLAS (OpenBLAS, MKL ...) from now on, in this process."""
    import torch  # deferred: the framework's light paths (`swingopt --help`, config errors) do not load torch
    from threadpoolctl import threadpool_limits  # deferred with torch

    torch.set_num_threads(n)
    threadpool_limits(n)
