"""Several XLA:CPU host devices (what the ``codescape`` command sets up on a laptop):
the compiled run loop must not hang there (batched LAPACK calls,
``devices.batched_lapack_ok``) and must give the one-device numbers' structure."""

import os
import subprocess
import sys
import textwrap

from codescape import devices

SCRIPT = textwrap.dedent("""
    import jax, jax.numpy as jnp, numpy as np
    import codescape as cs
    from codescape import devices
    from codescape.optim import covariance
    assert len(jax.devices()) == 2 and not devices.batched_lapack_ok()
    # the root cause: ten SVDs in a program that runs on both host devices
    # (one batched LAPACK call here never returned; one call per matrix does)
    ev = devices.BatchedFn(lambda X: jax.grad(lambda X: jnp.sum(jnp.sin(X) ** 2))(X))
    prog = jax.jit(lambda X: jax.vmap(covariance._thin_svd)(ev.traced(X).reshape(10, 25, 84)))
    jax.block_until_ready(prog(jnp.ones((250, 84))))
    t = cs.tasks.make("locomotion_84", steps=30)
    # GC-PFO's five regions (250 / 50 particles) in the compiled loop (the default)
    # (the float64 confirmation and its stability copies are not the loop: off, as a user may set them)
    r = cs.optimize(t, "gc-pfo", budget=500, seed=0, confirm=False)
    # vmapped tells run one run after another here (CMA-ES's eigendecomposition)
    c = cs.optimize_many(t, "cma-es", seeds=[0, 1, 2], budget=500, confirm=False)
    m = cs.optimize_many(t, "gc-pfo", seeds=[0, 1], budget=500, confirm=False)
    assert np.isfinite(r.best_loss) and len(m) == 2 and all(np.isfinite(x.best_loss) for x in c)
    # same first iteration up to float32 batch effects (later ones part: chaotic dynamics)
    a, b = m[0].history[0]["best_loss"], r.history[0]["best_loss"]
    assert abs(a - b) <= 1e-4 * abs(b), (a, b)
    print("ok")
""")


def test_compiled_loop_runs_on_two_host_devices():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=400)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_one_device_allows_batched_lapack():
    import jax

    assert devices.batched_lapack_ok(jax.devices()[:1])


def test_runs_limit_blas_threads_and_restore_them(monkeypatch):
    # jaxlib's LAPACK (CMA-ES's eigh) runs on SciPy's OpenBLAS, whose idle threads spin and
    # slow the next XLA program (devices.blas_threads); a run holds them at one thread
    import scipy.linalg  # noqa: F401  (loads SciPy's OpenBLAS)
    from threadpoolctl import threadpool_info, threadpool_limits

    import codescape

    def blas():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    task = codescape.tasks.make("locomotion_84", steps=10)
    inside = []
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas()
        assert any("scipy.libs" in path for path in before) and set(before.values()) == {2}
        codescape.optimize(task, "cma-es", budget=32, population=16, confirm=False,
                           callback=lambda row, X, L: inside.append(blas()))
        assert blas() == before  # restored
        assert inside and all(set(b.values()) == {1} and b.keys() == before.keys() for b in inside)
        monkeypatch.setenv("CODESCAPE_BLAS_THREADS", "off")
        inside.clear()
        codescape.optimize(task, "cma-es", budget=32, population=16, confirm=False,
                           callback=lambda row, X, L: inside.append(blas()))
        assert inside and all(b == before for b in inside)
