"""Several XLA:CPU host devices (what the ``codescape`` command sets up on a laptop):
the run loop must not hang there and must give the one-device numbers' structure."""

import os
import subprocess
import sys
import textwrap

from codescape import devices

SCRIPT = textwrap.dedent("""
    import jax, numpy as np
    import codescape as cs
    from codescape import devices
    assert len(jax.devices()) == 2 and not devices.whole_programs_ok()
    t = cs.tasks.make("locomotion_84", steps=30)
    r = cs.optimize(t, "gc-pfo", budget=500, seed=0, population=100, particles=50)
    m = cs.optimize_many(t, "gc-pfo", seeds=[0, 1], budget=500, population=100, particles=50)
    assert np.isfinite(r.best_loss) and len(m) == 2
    # same first iteration up to float32 batch effects (later ones part: chaotic dynamics)
    a, b = m[0].history[0]["best_loss"], r.history[0]["best_loss"]
    assert abs(a - b) <= 1e-4 * abs(b), (a, b)
    print("ok")
""")


def test_gc_pfo_runs_on_two_host_devices():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_one_device_allows_whole_programs():
    import jax

    assert devices.whole_programs_ok(jax.devices()[:1])
