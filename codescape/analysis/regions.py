"""Region sampling (paper section "Sampling Gradients Across Regions") and 2-D slices.

:func:`sample_regions` runs PFO on a task and takes the best design of each
iteration as a region mean; at each mean it draws ``N`` points from a Gaussian
with ``sigma = 0.2`` in the normalised box (clipped to the box, as the tasks
clip), evaluates their losses and gradients in one batch, and characterises the
region: the eigenspectrum of its gradient covariance, cumulative explained
variance, effective dimensionality, morphology/control contributions and its
quality (the negative best loss sampled in it, confirmed: that sample is
re-evaluated alone in float64, :meth:`~codescape.tasks.Task.confirm`; the
batch value is kept as ``found_best_loss``).

Long-horizon gradients through chaotic contact dynamics have heavy tails: one
exploding gradient can set a region's uncentred C alone. Each region therefore
also records its gradient-norm tail (``grad_norm_tail``: max / median norm;
``top_trace_share``: the share of tr C carried by its largest gradient) and,
for each reading of :data:`~codescape.analysis.structure.READINGS` (raw, the
paper's; unit-normalised; norm-clipped at the region's median), ED, the
eigenvectors needed for 90 % of the variance (``k90_*``) and the morphology
contribution (``morphology_*``). At each region's mean, ``ftle`` and ``ftle_max``
measure how chaotic the rollout is there (:mod:`codescape.analysis.chaos`): where
they are high, gradients are a poor guide.

Failed samples (a non-finite loss, or the task's ``worst_loss``) are left out of
a region's covariance and contributions and counted in ``n_failed``.

With ``out``, results are written as regions finish: ``means.npz`` (the PFO
trajectory, written once), ``regions/rNNNNN.npz`` per region and
``regions.csv`` (one row per finished region), all atomically; calling again
with the same ``out`` resumes where it stopped.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import io as cio
from ..config import to_dict
from ..devices import with_blas_threads
from ..runs import RunDir
from .chaos import CHAOS_COLUMNS, ftle
from .structure import (READINGS, components_for, contributions, effective_dimensionality, explained_variance,
                        gradient_covariance, gradient_tail, reweighted, spectrum)

__all__ = ["RegionSet", "sample_regions", "sample_region", "region_points", "region_key", "slice_2d", "default_samples",
           "ROW_COLUMNS"]

ROW_COLUMNS = [
    "region", "quality", "best_loss", "found_best_loss", "mean_loss", "effective_dimensionality",
    "morphology_contribution", "control_contribution", "n_samples", "n_failed", "pfo_loss",
    # the gradient-norm tail, and the structure under each reading of the gradients (structure.READINGS)
    "grad_norm_tail", "top_trace_share",
    *[f"{k}_{r}" for r in READINGS for k in ("ed", "k90", "morphology")],
    # how chaotic the rollout is at the region's mean (analysis.chaos)
    *CHAOS_COLUMNS,
]


def _row(z) -> dict:
    """The table row of one region's results (``ROW_COLUMNS``; NaN for a column an older run lacks)."""
    return {k: int(z[k]) if k == "region" else float(z[k]) if k in z else float("nan") for k in ROW_COLUMNS}


def default_samples(task) -> int:
    """The task's N per region (``task.region_samples``: the paper's for its tasks;
    otherwise ``max(100, ceil(1.25 dim))``, more samples than dimensions)."""
    return task.region_samples


@dataclass
class RegionSet:
    """Results of :func:`sample_regions`.

    Attributes:
      rows: one dict per region (``ROW_COLUMNS``), by region index.
      eigvals: ``(R, n)`` descending eigenvalues of each region's C.
      explained: ``(R, n)`` cumulative explained variance.
      means: ``(R, n)`` region means (normalised box).
      config: the record (task, seed, sizes, versions).
    """

    rows: list[dict]
    eigvals: np.ndarray
    explained: np.ndarray
    means: np.ndarray
    config: dict

    def column(self, name: str) -> np.ndarray:
        return np.asarray([r[name] for r in self.rows], dtype=float)

    @staticmethod
    def load(out) -> "RegionSet":
        out = Path(out)
        if not (out / "config.json").exists():
            raise FileNotFoundError(f"{out} is not an analysis directory (it has no config.json); "
                                    f"write one with: codescape analyze --task TASK --out {out}")
        cfg = cio.load_json(out / "config.json")
        files = sorted((out / "regions").glob("r*.npz"))
        if not files:
            raise FileNotFoundError(f"{out}: no finished regions yet (codescape analyze --out {out} resumes it)")
        rows, ev, ex, means = [], [], [], []
        for f in files:
            z = cio.load_npz(f)
            rows.append(_row(z))
            ev.append(z["eigvals"])
            ex.append(z["explained"])
            means.append(z["mean"])
        return RegionSet(rows, np.stack(ev), np.stack(ex), np.stack(means), cfg)


def region_points(task, mean, n_samples: int, sigma: float, key) -> jax.Array:
    """``n_samples`` points ``clip(mean + sigma * eta)``, ``(n_samples, dim)``."""
    eta = jax.random.normal(key, (n_samples, task.dim))
    return jnp.clip(jnp.asarray(mean, jnp.float32) + sigma * eta, -1.0, 1.0)


def _failed(task, L):
    bad = ~np.isfinite(L)
    if task.worst_loss is not None:
        bad |= L >= task.worst_loss
    return bad


def sample_region(task, mean, n_samples: int, sigma: float, key, chaos_directions: int = 4) -> dict:
    """Sample one region and characterise it (see the module docstring); ``chaos_directions``:
    tangent directions of its ``ftle`` (0: not measured, NaN).

    Returns a dict with the row fields plus ``eigvals``, ``eigvecs``,
    ``explained``, ``grads`` and ``losses`` (all numpy).
    """
    X = region_points(task, mean, n_samples, sigma, key)
    L, G = task.batch_value_and_grad(X)
    L, G = np.asarray(L, np.float64), np.asarray(G, np.float64)
    bad = _failed(task, L) | ~np.all(np.isfinite(G), axis=1)
    Gv = G[~bad]
    if Gv.shape[0] == 0:
        lam, V = np.zeros(task.dim), np.eye(task.dim)
        mc = (float("nan"), float("nan"))
    else:
        lam, V = spectrum(gradient_covariance(Gv))
        mc = contributions(Gv, task.space)
    readings = {}
    for r in READINGS:
        if Gv.shape[0] == 0:
            readings.update({f"ed_{r}": 0.0, f"k90_{r}": 0, f"morphology_{r}": float("nan")})
            continue
        Gr = reweighted(Gv, r)
        lam_r = lam if r == "raw" else spectrum(gradient_covariance(Gr))[0]
        readings.update({f"ed_{r}": effective_dimensionality(lam_r), f"k90_{r}": components_for(lam_r),
                         f"morphology_{r}": contributions(Gr, task.space)[0]})
    tail, share = gradient_tail(Gv) if Gv.shape[0] else (float("nan"), float("nan"))
    Lv = L[~bad]
    found = float(Lv.min()) if Lv.size else float("inf")
    # the quality is confirmed: the best sample re-evaluated alone in float64
    best = float(task.confirm(np.asarray(X)[~bad][np.argmin(Lv)][None])[0]) if Lv.size else float("inf")
    chaos = {k: float("nan") for k in CHAOS_COLUMNS}
    if chaos_directions:
        try:
            chaos = ftle(task, mean, jax.random.fold_in(key, 1), directions=chaos_directions)
        except NotImplementedError:  # a task without a state trajectory (a custom loss)
            pass
    return {
        **chaos,
        "quality": -best,
        "best_loss": best,
        "found_best_loss": found,
        "mean_loss": float(Lv.mean()) if Lv.size else float("inf"),
        "effective_dimensionality": effective_dimensionality(lam),
        "morphology_contribution": mc[0],
        "control_contribution": mc[1],
        "n_samples": int(n_samples),
        "n_failed": int(bad.sum()),
        "grad_norm_tail": tail,
        "top_trace_share": share,
        **readings,
        "eigvals": lam,
        "eigvecs": V,
        "explained": explained_variance(lam),
        "grads": G,
        "losses": L,
    }


def region_key(seed: int, r: int):
    """The key of region ``r``'s samples: from the seed and the index only (resumable in any order)."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), 7), r)


@with_blas_threads
def sample_regions(
    task,
    n_regions: int = 1000,
    n_samples: int | None = None,
    sigma: float | None = None,
    seed: int = 0,
    out=None,
    population: int | None = None,
    pfo_hparams: dict | None = None,
    progress: bool = False,
    stop_after: int | None = None,
    compiled_loop: bool | None = None,
    chaos_directions: int = 4,
) -> RegionSet:
    """Sample ``n_regions`` regions along a PFO trajectory (module docstring).

    Args:
      task: any task.
      n_regions: regions (= PFO iterations); the paper uses 1,000.
      n_samples: points per region (default :func:`default_samples`).
      sigma: the sampling standard deviation in box units (default the task's
        ``info.region_sigma``; paper: 0.2).
      seed: seeds the PFO run and every region's samples.
      out: directory for resumable results.
      population: PFO candidates per iteration (default: the task's default).
      pfo_hparams: PFO hyperparameters (default: the paper's sigma = 0.2, P = 50).
      progress: print progress and an ETA to stderr.
      stop_after: stop (raise KeyboardInterrupt) after this many new regions.
      compiled_loop: the PFO run's loop (:func:`~codescape.optim.optimize`; None:
        its default, compiled). The study passes False, so that the PFO run
        reuses the task's compiled batch evaluation.
      chaos_directions: random directions of each region's ``ftle``
        (:func:`~codescape.analysis.chaos.ftle`); 0: not measured.
    """
    sigma = float(task.info.region_sigma if sigma is None else sigma)
    if n_regions < 1:
        raise ValueError(f"n_regions must be >= 1, got {n_regions}")
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    n_samples = int(n_samples or default_samples(task))
    if n_samples < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples}")
    from ..optim.loop import default_population

    population = int(population or default_population(task, "pfo"))
    pfo_hparams = dict(pfo_hparams or {})
    record = {
        "task": task.name,
        "task_config": to_dict(task.config),
        "n_regions": int(n_regions),
        "n_samples": n_samples,
        "sigma": float(sigma),
        "seed": int(seed),
        "population": population,
        "pfo_hparams": pfo_hparams,
        "chaos_directions": int(chaos_directions),
        "versions": cio.versions(),
    }
    out = Path(out) if out is not None else None
    if out is not None:
        run = RunDir(out)
        run.check_record(record)
        run.write_record(record)

    means, pfo_losses = _trajectory(task, out, n_regions, population, seed, pfo_hparams, compiled_loop)
    results = _regions(task, out, means, pfo_losses, n_samples, sigma, seed, chaos_directions, progress, stop_after)
    order = sorted(results)
    rows = [_row(results[r]) for r in order]
    return RegionSet(
        rows,
        np.stack([np.asarray(results[r]["eigvals"]) for r in order]),
        np.stack([np.asarray(results[r]["explained"]) for r in order]),
        means,
        record,
    )


def _trajectory(task, out, n_regions, population, seed, pfo_hparams, compiled_loop):
    """The PFO trajectory: the best design of every iteration, and its loss (``means.npz``)."""
    from ..optim.loop import optimize

    means_file = out / "means.npz" if out is not None else None
    if means_file is not None and means_file.exists():
        z = cio.load_npz(means_file)
        return z["means"], z["losses"]
    best_x, best_l = [], []

    def keep(row, X, L):
        j = int(np.argmin(L))
        best_x.append(X[j])
        best_l.append(float(L[j]))

    optimize(task, "pfo", budget=n_regions * population, seed=seed, population=population,
             callback=keep, confirm=False, compiled_loop=compiled_loop, progress=False, **pfo_hparams)
    means, pfo_losses = np.stack(best_x), np.asarray(best_l)
    if means_file is not None:
        cio.save_npz(means_file, means=means, losses=pfo_losses)
    return means, pfo_losses


def _regions(task, out, means, pfo_losses, n_samples, sigma, seed, chaos_directions, progress, stop_after) -> dict:
    """Every region at the trajectory's means, resumable one by one (``regions/rNNNNN.npz``)."""
    n_regions = len(means)
    results: dict[int, dict] = {}
    if out is not None:
        for f in (out / "regions").glob("r*.npz"):
            z = cio.load_npz(f)
            results[int(z["region"])] = z
    todo = [r for r in range(n_regions) if r not in results]
    t0, done = time.perf_counter(), 0
    for r in todo:
        if stop_after is not None and done >= stop_after:
            raise KeyboardInterrupt(f"stopped after {done} regions (stop_after)")
        res = sample_region(task, means[r], n_samples, sigma, region_key(seed, r), chaos_directions)
        z = {k: res[k] for k in ROW_COLUMNS if k in res}
        z.update(region=r, pfo_loss=float(pfo_losses[r]), eigvals=res["eigvals"], explained=res["explained"], mean=means[r])
        results[r] = z
        if out is not None:
            cio.save_npz(out / "regions" / f"r{r:05d}.npz", **z)
            _write_rows(out, results)
        done += 1
        if progress:
            el = time.perf_counter() - t0
            eta = el / done * (len(todo) - done)
            sys.stderr.write(f"\rregion {len(results)}/{n_regions}  ED {z['effective_dimensionality']:.2f}  "
                             f"quality {z['quality']:.4g}  eta {eta:.0f}s ")
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    if out is not None:
        _write_rows(out, results)
    return results


def _write_rows(out: Path, results: dict):
    rows = [_row(results[r]) for r in sorted(results)]
    cio.write_table(out / "regions.csv", rows, ROW_COLUMNS)


def slice_2d(task, center, u, v, n: int = 50, span: float = 1.0, offsets=None):
    """Losses on the plane ``center + a u + b v`` over an ``n x n`` grid.

    Args:
      center: ``(dim,)`` design.
      u, v: ``(dim,)`` directions (not normalised here).
      n: grid points per axis (paper: 50).
      span: ``a, b`` run over ``linspace(-span, span, n)``.
      offsets: optional ``(a, b)`` grids instead.
    Returns:
      ``(a, b, values)`` with ``values[i, j] = loss(center + a[i] u + b[j] v)``
      (points outside the box are clipped by the task).
    """
    center, u, v = (np.asarray(w, np.float64).reshape(-1) for w in (center, u, v))
    if not (center.shape == u.shape == v.shape == (task.dim,)):
        raise ValueError(f"center, u and v must have shape ({task.dim},)")
    a, b = (np.linspace(-span, span, n), np.linspace(-span, span, n)) if offsets is None else map(np.asarray, offsets)
    P = center[None, None] + a[:, None, None] * u[None, None] + b[None, :, None] * v[None, None]
    flat = P.reshape(-1, task.dim).astype(np.float32)
    vals = []
    for i in range(0, flat.shape[0], 500):
        vals.append(np.asarray(task.batch_loss(jnp.asarray(flat[i : i + 500]))))
    return a, b, np.concatenate(vals).reshape(len(a), len(b))
