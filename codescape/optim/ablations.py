"""The paper's two ablations of GC-PFO (Section V): "w/o P2" (the eigenvalues kept
fall from n to 1 over the run) and "w/o P3" (morphology and control moved apart)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from .registry import register
from .covariance import bias
from .pfo import GCPFO, PFOState

__all__ = ["GCPFONoP2", "GCPFONoP3"]


@register
@dataclass(frozen=True)
class GCPFONoP2(GCPFO):
    """Ablation "w/o P2": only the top ``k_i`` eigenvalues are kept, ``k_i``
    falling linearly from ``n`` (first iteration) to 1 (last iteration); Lambda~
    is then formed from the truncated spectrum (its mean over all n).

    C has rank at most ``P`` (``particles``), so while ``k_i >= P`` nothing is cut and the
    ablation equals GC-PFO (the first ``(n - P) / (n - 1)`` of the run: 69% on
    Locomotion_155 with P = 50). ``k_from="particles"`` (codescape's option, not the
    paper's) lets ``k_i`` fall from ``min(P, n)`` instead, so that it cuts from the start.
    """

    name: ClassVar[str] = "gc-pfo-no-p2"
    role: ClassVar[str] = "ablation"
    label: ClassVar[str] = "GC-PFO w/o P2"
    colour: ClassVar[str] = "tab:brown"
    rank: ClassVar[float] = 2
    k_from: str = "n"

    def validate(self):
        super().validate()
        if self.k_from not in ("n", "particles"):
            raise ValueError(f"k_from must be one of ('n', 'particles'), got {self.k_from!r}")

    def directions(self, lam, V, i, state, eps):
        n = V.shape[0]
        top = n if self.k_from == "n" else min(self.particles, n)
        iters = state.hp["iterations"]
        frac = jnp.where(iters > 1, i / jnp.maximum(iters - 1, 1), 1.0)
        k = jnp.round(top - (top - 1) * jnp.clip(frac, 0.0, 1.0))
        lam = jnp.where(jnp.arange(lam.shape[0]) < k, lam, 0.0)
        return bias(lam, V, n, eps, sqrt=self.step == "sqrt")


@register
@dataclass(frozen=True)
class GCPFONoP3(GCPFO):
    """Ablation "w/o P3": from iteration ``after`` on (default 20), each iteration
    a random half of each region's particles moves only in morphology
    dimensions and the other half only in control dimensions (the step is
    masked). Needs the task's morphology mask (the loop passes it to ``init``)."""

    name: ClassVar[str] = "gc-pfo-no-p3"
    role: ClassVar[str] = "ablation"
    label: ClassVar[str] = "GC-PFO w/o P3"
    colour: ClassVar[str] = "tab:pink"
    rank: ClassVar[float] = 3
    after: int = 20

    def init(self, key, dim: int, morphology=None) -> PFOState:
        m = None if morphology is None else np.asarray(morphology, bool)
        if m is None or m.shape != (dim,) or m.all() or not m.any():
            raise ValueError(
                "gc-pfo-no-p3 needs the task's morphology mask, with both morphology and control "
                f"parameters (shape ({dim},)); got {None if m is None else f'{int(m.sum())} of {m.size} morphology'}"
            )
        return super().init(key, dim, morphology=m)

    def step_mask(self, key, state, shape):
        R, P, n = shape
        half = jax.vmap(lambda k: jax.random.permutation(k, P) < P // 2)(jax.random.split(key, R))  # (R, P)
        morph = state.morph[None, None, :]
        mask = jnp.where(half[..., None], morph, ~morph).astype(state.x.dtype)
        return jnp.where(state.iteration >= self.after, mask, jnp.ones_like(mask))
