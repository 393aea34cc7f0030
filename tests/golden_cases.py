"""The fixed designs and short horizons of the golden numerics (see make_golden.py)."""

import platform
from pathlib import Path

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

#: the tasks whose float64 case is their float64 confirmation, not a value-and-gradient batch
CONFIRMED = ("manipulation_216", "manipulation_320")


def designs(dim: int) -> np.ndarray:
    """16 designs (the smoke study's batch): the box centre, 14 random ones, and one with
    coordinates on the bounds."""
    rng = np.random.default_rng(20261213)
    X = np.zeros((16, dim))
    X[1:15] = rng.uniform(-0.9, 0.9, (14, dim))
    X[15] = np.where(rng.uniform(size=dim) < 0.5, -1.0, 1.0) * (rng.uniform(size=dim) < 0.3)
    return X


#: the instruction-set extensions whose presence changes the kernels XLA:CPU compiles
SIMD = ("sse4_1", "sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512dq", "avx512cd", "avx512bw",
        "avx512vl", "avx512_vnni", "avx512_bf16", "avx512_fp16", "avx_vnni", "neon", "asimd", "sve")


def machine() -> str:
    """The CPU the numerics were computed on: its model and SIMD extensions (XLA:CPU
    compiles for the host, so the same jax on another CPU may round differently)."""
    model, flags = "", set()
    info = Path("/proc/cpuinfo")
    if info.exists():
        for line in info.read_text().splitlines():
            key, _, val = line.partition(":")
            key = key.strip()
            if key == "model name" and not model:
                model = val.strip()
            elif key in ("flags", "Features") and not flags:
                flags = set(val.split())
    model = model or platform.processor() or "unknown CPU"
    return f"{platform.machine()} {model}: {' '.join(f for f in SIMD if f in flags)}"
