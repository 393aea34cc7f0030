"""The fixed designs and short horizons of the golden numerics (see make_golden.py)."""

import numpy as np

#: per task: config overrides that shrink it (the same keys a user sets): the tasks'
#: own small settings (``TaskInfo.small``), which the smoke study and the registry
#: tests use too, so that their float32 programs are compiled once per test run
CASES = {
    "locomotion_84": dict(steps=100),
    "locomotion_155": dict(steps=100),
    "manipulation_216": dict(steps=60, n_envs=2),
    "manipulation_320": dict(steps=60, n_envs=2),
}


def designs(dim: int) -> np.ndarray:
    """16 designs (the smoke study's batch): the box centre, 14 random ones, and one with
    coordinates on the bounds."""
    rng = np.random.default_rng(20261213)
    X = np.zeros((16, dim))
    X[1:15] = rng.uniform(-0.9, 0.9, (14, dim))
    X[15] = np.where(rng.uniform(size=dim) < 0.5, -1.0, 1.0) * (rng.uniform(size=dim) < 0.3)
    return X
