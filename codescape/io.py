"""Atomic, pickle-free files: JSON, NPZ, CSV tables, designs, run metadata."""

from __future__ import annotations

import csv
import functools
import io
import json
import os
import platform
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = [
    "atomic_write",
    "save_json",
    "load_json",
    "save_npz",
    "load_npz",
    "write_table",
    "read_table",
    "load_design",
    "versions",
    "jsonable",
]


def atomic_write(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def jsonable(o):
    """The JSON form of numpy values and paths (``json.dumps(default=jsonable)``)."""
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if hasattr(o, "__array__"):
        return np.asarray(o).tolist()
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def save_json(path, obj) -> Path:
    return atomic_write(path, (json.dumps(obj, indent=2, default=jsonable, sort_keys=False) + "\n").encode())


def load_json(path):
    with open(path) as f:
        return json.load(f)


def save_npz(path, **arrays) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return atomic_write(path, buf.getvalue())


def load_npz(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def write_table(path, rows: list[dict], columns: list[str] | None = None) -> Path:
    """Write ``rows`` (dicts) as CSV, atomically."""
    columns = columns or (list(rows[0]) if rows else [])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in columns})
    return atomic_write(path, buf.getvalue().encode())


def read_table(path) -> list[dict]:
    """Read a CSV table written by :func:`write_table`, numbers parsed as floats/ints."""

    def parse(v):
        try:
            f = float(v)
        except (TypeError, ValueError):
            return v
        return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f

    with open(path, newline="") as f:
        return [{k: parse(v) for k, v in r.items()} for r in csv.DictReader(f)]


def load_design(path, dim: int | None = None) -> np.ndarray:
    """Load a design (normalised coordinates) from ``.npz`` (array ``x``),
    ``.npy``, ``.json`` (a list, or an object with key ``x``) or text (numbers
    separated by white space)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"design file not found: {path}")
    suffix = path.suffix.lower()
    kinds = {".npz": "an .npz archive with an array 'x'", ".npy": "a numeric .npy array",
             ".json": "a JSON list of numbers, or an object with key 'x'"}
    expected = kinds.get(suffix, "a text file of numbers separated by white space")
    try:
        if suffix == ".npz":
            z = load_npz(path)
            if "x" not in z:
                raise ValueError(f"{path}: an .npz design needs an array 'x'; found {sorted(z)}")
            x = z["x"]
        elif suffix == ".npy":
            x = np.load(path, allow_pickle=False)
        elif suffix == ".json":
            obj = load_json(path)
            x = np.asarray(obj["x"] if isinstance(obj, dict) else obj, dtype=np.float64)
        else:
            x = np.loadtxt(path, dtype=np.float64)
        x = np.asarray(x, dtype=np.float64)
    except (ValueError, TypeError, KeyError, OSError, EOFError, zipfile.BadZipFile) as e:
        if str(e).startswith(f"{path}:"):
            raise
        raise ValueError(f"{path} is not a valid design file: expected {expected} "
                         f"({type(e).__name__})") from None
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    if dim is not None and x.shape != (dim,):
        raise ValueError(f"{path}: design has {x.size} entries, the task needs {dim}")
    return x


@functools.lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else ``platform.processor()``). XLA compiles
    for the CPU it runs on, so two models can round a float64 program differently."""
    return _cpuinfo("model name") or platform.processor() or "unknown"


def _cpuinfo(field: str) -> str | None:
    """The first ``field`` line of ``/proc/cpuinfo`` (its value), or None where there is none."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(field):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


#: the instruction-set features that change how XLA vectorises a float64 program
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl", "avx512_bf16", "amx_tile")


@functools.lru_cache(maxsize=1)
def cpu_features() -> str:
    """The CPU's vector features among :data:`SIMD_FLAGS` (``/proc/cpuinfo``), space-separated;
    ``"unknown"`` where they cannot be read. A virtual machine may hide the model name, and two
    machines that report the same model can still compile the same program differently."""
    flags = _cpuinfo("flags")
    if flags is None:
        return "unknown"
    have = set(flags.split())
    return " ".join(x for x in SIMD_FLAGS if x in have)


def versions() -> dict[str, str]:
    """Versions of Python, the platform and the numerical stack (from the installed
    distributions' metadata), the CPU model and vector features, and the git commit of the codescape source,
    for run records."""
    from importlib import metadata

    out = {"python": sys.version.split()[0], "platform": platform.platform(), "cpu": cpu_model(),
           "cpu_features": cpu_features()}
    for dist in ("codescape", "jax", "jaxlib", "optax", "evosax", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "missing"
    out.update(source_commit())  # once per process
    try:
        import jax

        out["devices"] = ", ".join(str(d) for d in jax.devices())
    except Exception:  # pragma: no cover
        pass
    return out


@functools.lru_cache(maxsize=1)
def source_commit() -> dict[str, str]:
    """``{"git_commit": sha, "git_dirty": "yes" | "no"}`` of the git checkout the
    codescape package is imported from (``"unknown"`` outside one: an installed wheel), taken
    once per process, when the code it runs was loaded. ``git_dirty`` is about what computes:
    uncommitted changes to the package or ``pyproject.toml``; results and docs do not count."""
    import subprocess

    src = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            raise OSError(sha.stderr)
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "codescape",
                             "pyproject.toml"], cwd=src, capture_output=True, text=True, timeout=10)
        return {"git_commit": sha.stdout.strip(), "git_dirty": "yes" if st.stdout.strip() else "no"}
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": "unknown", "git_dirty": "unknown"}
