"""A confirmed loss with its spread: how much it moves under perturbations the size of rounding.

A confirmed loss (:meth:`~codescape.tasks.Task.confirm`) is the float64 loss of one design, and for
most designs it is the loss of every design near it too. Near chaotic gaits it is one sample:
another machine, whose compiler rounds the same float64 program differently in its last bits,
can get another loss, or a diverged one. :func:`stability` re-evaluates ``k`` copies of each
design moved by ``eps`` along seeded random unit directions, each alone in float64 as
``confirm`` does, and reports the loss with the median, lowest and highest of the copies.

**Why ``eps = 1e-12`` (box units, the length of the move).** It stands for rounding: it is
about 5,000 float64 ulps of a unit coordinate (2.2e-16 each), the size of the round-off a
float64 rollout accumulates in its state within its first steps, which is where two compiled
programs of one model part; it is ten thousand times below float32's resolution of a design
(the search's: 1.2e-7), and far below any manufacturing tolerance. A smooth design's loss moves
by ``|grad L| * eps`` (below 1e-9 for gradients up to 1e3, measured on the tests' sensitive gait:
6e-10); a chaotic one's by as much as it moves between machines (``docs/numerics.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Stability", "stability", "EPS", "K", "TOLERANCE", "EXACT"]

#: the default length of each move, box units (module docstring)
EPS = 1e-12
#: the default number of moved copies
K = 16
#: the spread (``high - low``) above which the study marks a design as not reproducible
TOLERANCE = 1e-6
#: a loss evaluated again reproduces a recorded one when it is this close (a smooth design's copies agree to it)
EXACT = 1e-9


@dataclass(frozen=True)
class Stability:
    """Each design's float64 loss with the spread of its moved copies.

    Attributes:
      loss: ``(B,)`` the float64 loss of each design (as :meth:`~codescape.tasks.Task.confirm`).
      median, low, high: ``(B,)`` the median, lowest and highest loss of its ``k`` moved copies;
        a copy whose loss is not finite counts as ``+inf`` (never dropped).
      diverged: ``(B,)`` whether any copy diverged (a loss that is not finite, or at least the
        task's ``worst_loss``).
      losses: ``(B, k)`` every copy's loss.
      eps, k, seed: the moves.
    """

    loss: np.ndarray
    median: np.ndarray
    low: np.ndarray
    high: np.ndarray
    diverged: np.ndarray
    losses: np.ndarray
    eps: float
    k: int
    seed: int

    @property
    def spread(self) -> np.ndarray:
        """``high - low`` (``inf`` where a copy's loss was not finite)."""
        return self.high - self.low

    def row(self, i: int = 0) -> dict:
        """Design ``i``'s numbers as a plain dict (what run records and ``best.npz`` hold)."""
        return {"loss": float(self.loss[i]), "median": float(self.median[i]), "low": float(self.low[i]),
                "high": float(self.high[i]), "diverged": bool(self.diverged[i]), "eps": float(self.eps),
                "k": int(self.k), "seed": int(self.seed)}


def directions(seed: int, k: int, dim: int) -> np.ndarray:
    """``k`` seeded random unit directions in ``dim`` dimensions (the same for every design)."""
    U = np.random.default_rng([int(seed), 104729]).normal(size=(int(k), int(dim)))
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def stability(task, X, k: int = K, eps: float = EPS, seed: int = 0) -> Stability:
    """The float64 loss of each design of ``X`` (``(B, dim)`` or ``(dim,)``) and of ``k`` copies
    moved by ``eps`` (box units) along seeded random unit directions, each evaluated alone in
    float64 (:meth:`~codescape.tasks.Task.confirm`; module docstring for the choice of ``eps``).
    A copy that leaves the box is clipped, as every loss clips."""
    X = np.atleast_2d(np.asarray(X, np.float64))
    if X.shape[1] != task.dim:
        raise ValueError(f"{task.name}: designs must have shape (B, {task.dim}); got {X.shape}")
    if int(k) < 1 or not eps > 0:
        raise ValueError(f"k must be >= 1 and eps > 0; got k={k}, eps={eps}")
    U = directions(seed, k, task.dim)
    moved = (X[:, None, :] + eps * U[None]).reshape(-1, task.dim)
    L = task.confirm(np.concatenate([X, moved]))
    loss, copies = L[: len(X)], L[len(X):].reshape(len(X), int(k))
    worst = getattr(task, "worst_loss", None)
    bad = ~np.isfinite(copies) | (copies >= worst if worst is not None else False)
    ranked = np.where(np.isfinite(copies), copies, np.inf)
    return Stability(loss, np.median(ranked, axis=1), ranked.min(axis=1), ranked.max(axis=1), bad.any(axis=1),
                     copies, float(eps), int(k), int(seed))
