"""Numerics held fixed: every task's losses and gradients at fixed designs equal the
stored reference (``tests/data/golden.npz``, written by ``tests/make_golden.py``).

History of the reference: written before the code was reorganised; rewritten when the
manipulation contacts changed (momentum-conserving object contacts, the finger-finger
contact against the other finger's surface, wall friction, damping after the update,
Manipulation_216's curvature range). The locomotion entries then stayed bit-identical
except for one earlier intended change: the box clip passes the one-sided derivative
at exactly +-1 (``tasks.space.clip_to_box``), so gradient entries of coordinates on a
bound are twice what ``jnp.clip`` gave. Rewritten when the PBD engine's spring forces
and buckling projection moved from index gathers and scatter-adds to shifted rung rows
(``pbd.spring_forces``) and manipulation's reverse mode stored every step
(``checkpoint_every=1``): against the previous reference, float64 agreed to 1e-14
relative (losses and gradients of both tasks), float32 to 2e-4; locomotion unchanged.
Then rewritten on the tasks' small settings and 16 designs (the smoke study's programs).
Rewritten when parts of the PBD step were materialised to steer XLA:CPU's fusion
(``codescape.physics.xla``: the object's angle's cosine and sine, the buckling blocks in
coordinates, the particle-environment projection): against the previous reference,
float64 agreed to 7e-15 relative (losses 1e-16), float32 to 3e-6; locomotion unchanged.
Rewritten when manipulation's batched paths moved to sub-batches of 10 designs per device
(``vg_sub_batch``, new ``loss_sub_batch``): the 16 designs run as 10 + 6 on one device,
a different compiled batch shape, so float32 moved by round-off (losses 3e-6, gradients
1e-4 relative) and float64 by 1e-14; locomotion unchanged.
Rewritten when the object contacts were written in coordinates and the buckling
triangle got a hand-written tangent rule (``physics.buckling.triangle_correction``): losses
bit-identical, gradients moved by round-off (float64 1e-15, float32 1e-6 relative);
locomotion unchanged.

Rewritten on a second kind of machine (AMD EPYC with AVX2, no AVX-512; the reference
had come from Intel Xeons): there float64 locomotion differed from the reference by
round-off (losses 1.4e-15 and 5.7e-15, gradients 2e-13 and 3e-12 of their largest entry:
the gaits' chaos grows round-off), everything else was bit-identical. The
reference now records its machine (``golden_cases.machine``: the CPU model and its SIMD
extensions), as XLA:CPU compiles for the host CPU.
Rewritten on that machine when the object contacts came to correct only the samples
near the object, gathered into chunks, and the buckling passes were skipped in steps
where no triangle buckles (``pbd.Config.skip_inactive``): Manipulation_320's float64
gradients moved by 2.1e-15 of their largest entry (sums over gathered samples),
everything else was bit-identical.

With the jax version and the machine the reference was made with, they must be
bit-identical; with another version or on another CPU (other compiled kernels), equal
to float round-off over the short horizon.
"""

import jax
import numpy as np
import pytest

from golden_cases import CASES, machine
from make_golden import compute


GOLDEN = np.load(__import__("pathlib").Path(__file__).parent / "data" / "golden.npz")
SAME_KERNELS = str(GOLDEN["jax_version"]) == jax.__version__ and str(GOLDEN.get("machine", "")) == machine()


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("name", sorted(CASES))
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
