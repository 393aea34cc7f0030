"""The fixed designs and short horizons of the golden numerics (see make_golden.py)."""

import numpy as np

#: per task: config overrides that shrink it (the same keys a user sets)
CASES = {
    "locomotion_84": dict(steps=120),
    "locomotion_155": dict(steps=120),
    "manipulation_216": dict(steps=80, n_envs=2),
    "manipulation_320": dict(steps=80, n_envs=2),
}


def designs(dim: int) -> np.ndarray:
    """Four designs: the box centre, two random ones, and one with coordinates on the bounds."""
    rng = np.random.default_rng(20261213)
    X = np.zeros((4, dim))
    X[1:3] = rng.uniform(-0.9, 0.9, (2, dim))
    X[3] = np.where(rng.uniform(size=dim) < 0.5, -1.0, 1.0) * (rng.uniform(size=dim) < 0.3)
    return X
