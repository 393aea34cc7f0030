"""Write ``tests/data/golden.npz``: losses and gradients of fixed designs of every
registered task (short horizons, float32 and float64; the manipulation tasks' float64
case is their float64 confirmation), the reference that
``tests/test_golden.py`` holds the code to. Rerun only when the numerics are meant
to change, and say so in the commit.

    python tests/make_golden.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from golden_cases import CASES, CONFIRMED, designs, machine  # noqa: E402

from codescape import tasks  # noqa: E402


def compute(name: str, dtype: str) -> dict[str, np.ndarray]:
    """Losses and gradients of the case's designs; for a manipulation task in float64, the
    float64 confirmation (:meth:`~codescape.tasks.Task.confirm`, the path of every reported
    loss) instead: its value-and-gradient program costs 20-35 s of compiling, and the
    finite-difference checks of ``tests/test_manipulation.py`` hold its float64 gradients."""
    task = tasks.make(name, **CASES[name])
    X = jnp.asarray(designs(task.dim), dtype)
    if dtype == "float64" and name in CONFIRMED:
        return {"confirm": task.confirm(np.asarray(X))}
    L, G = task.batch_value_and_grad(X)
    return {"loss": np.asarray(L), "grad": np.asarray(G)}


def main():
    out = {}
    for name in sorted(CASES):
        for dtype in ("float32", "float64"):
            with jax.enable_x64(dtype == "float64"):
                for k, v in compute(name, dtype).items():
                    out[f"{name}/{dtype}/{k}"] = v
    out["jax_version"] = np.asarray(jax.__version__)
    out["machine"] = np.asarray(machine())
    path = Path(__file__).parent / "data" / "golden.npz"
    if path.exists():  # what moved against the reference it replaces
        old = np.load(path)
        for k in sorted(k for k in out if "/" in k and k in old):
            rel = np.abs(out[k] - old[k]).max() / max(np.abs(old[k]).max(), 1e-300)
            print(f"{k:36s} max relative change {rel:.1e}")
    np.savez(path, **out)
    print(f"wrote {path} ({len(out)} arrays, jax {jax.__version__}, {out['machine']})")


if __name__ == "__main__":
    main()
