"""pipeline/threads.py: ``torch_threads`` reaches the solver libraries' own BLAS pools, loaded before or after the call.

Each case runs in a fresh interpreter: a pool's thread count is process state, and the point is the order of loading.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

N = 1 if (os.cpu_count() or 1) > 1 else 2
"""A thread count that differs from the pools' default (one per core), so that an unset pool shows."""

IPOPT_SOLVE = """
import casadi as ca
x = ca.MX.sym("x", 2)
ca.nlpsol("s", "ipopt", {"x": x, "f": ca.sumsqr(x)}, {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})(x0=[1, 1])
"""

REPORT = """
from threadpoolctl import threadpool_info
import torch
print("torch", torch.get_num_threads())
for info in threadpool_info():
    print(info["filepath"].rsplit("/", 1)[-1], info["num_threads"])
"""


def _pools(script: str) -> dict[str, int]:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", script + REPORT], capture_output=True, text=True, env=env, timeout=120, check=True).stdout
    return {name: int(n) for name, n in (line.rsplit(" ", 1) for line in out.strip().splitlines())}


def _casadi_blas(pools: dict[str, int]) -> int:
    found = [n for name, n in pools.items() if name.startswith("libcasadi-tp-openblas")]
    assert len(found) == 1, f"CasADi's OpenBLAS not among the loaded pools: {sorted(pools)}"
    return found[0]


@pytest.mark.parametrize("order", ["set_threads first", "ipopt first"])
def test_casadi_openblas_follows_torch_threads(order: str) -> None:
    """The thread count reaches IPOPT's OpenBLAS whether IPOPT loads it after set_threads (the CLI's order) or before."""
    call = f"from swingopt.pipeline.threads import set_threads\nset_threads({N})\n"
    script = call + IPOPT_SOLVE if order == "set_threads first" else IPOPT_SOLVE + call
    pools = _pools(script)
    assert pools["torch"] == N
    assert _casadi_blas(pools) == N
    assert all(n == N for name, n in pools.items() if "openblas" in name), pools


def test_without_set_threads_the_casadi_pool_has_its_default() -> None:
    """The control: without the call the pool runs one thread per core, so the test above can see a missed pool."""
    register = "from swingopt.pipeline.threads import _register_private_openblas\n_register_private_openblas()\n"
    assert _casadi_blas(_pools(register + IPOPT_SOLVE)) != N
