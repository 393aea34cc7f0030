"""Numerics held fixed: every task's losses and gradients at fixed designs equal the
stored reference (``tests/data/golden.npz``, written by ``tests/make_golden.py``).

The reference records the jax version and the machine it was made on (the CPU model and
its SIMD extensions: XLA:CPU compiles for the host CPU). With both the same, the numbers
must be bit-identical; with another jax or on another CPU (other compiled kernels), equal
to float round-off over the short horizon. Every rewrite of the reference says in its
commit what moved and by how much (``git log tests/data/golden.npz``); the last one: the
manipulation tasks' float64 case is their float64 confirmation (``make_golden.compute``),
within 1.6e-15 of the batch's float64 losses it replaces, and it runs without ``-m slow`` on
both tasks; nothing else moved (written on an AMD EPYC with AVX-512, bit-identical to the
AVX2 reference before it).
"""

import jax
import numpy as np
import pytest

from conftest import grouped
from golden_cases import CASES, machine
from make_golden import compute


GOLDEN = np.load(__import__("pathlib").Path(__file__).parent / "data" / "golden.npz")
SAME_KERNELS = str(GOLDEN["jax_version"]) == jax.__version__ and str(GOLDEN.get("machine", "")) == machine()


# the manipulation cases run in the xdist group of the other tests that compile their programs
# (conftest.GROUPS), one after another, so that each program compiles once
PARAMS = [grouped(n, d) for n in sorted(CASES) for d in ("float32", "float64")]


@pytest.mark.parametrize("name, dtype", PARAMS)
def test_numerics_unchanged(name, dtype):
    with jax.enable_x64(dtype == "float64"):
        got = compute(name, dtype)
    for k, v in got.items():
        want = GOLDEN[f"{name}/{dtype}/{k}"]
        if SAME_KERNELS:
            np.testing.assert_array_equal(v, want, err_msg=f"{name}/{dtype}/{k}")
        else:  # another jax or another CPU
            tol = 1e-9 if dtype == "float64" else 1e-3
            np.testing.assert_allclose(v, want, rtol=tol, atol=tol * np.abs(want).max(), err_msg=f"{name}/{dtype}/{k}")
