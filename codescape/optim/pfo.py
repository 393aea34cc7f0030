"""GC-PFO (Vaish & Brock, "Identifying and Exploiting Structure in Robot
Co-Design", RA-L 2026, Algorithm 1) and PFO; the paper's two ablations are in ``ablations.py``.

Per iteration ``i`` of ``iters``, for each of ``R`` regions of ``P`` particles
(equation numbers as printed in the paper):

1. evaluate losses ``L_rj`` and gradients (the loop does this);
2. resample ``P`` particles with ``p_rj ∝ exp(-L_rj / tau_i)``,
   ``tau_i = 1 / (1 + kappa i / iters)``                       (Algorithm 1, Resample);
3. ``C_r = 1/P sum_j g_j g_j^T``                                 (Eq. (3));
4. ``C_r = V_r Lambda_r V_r^T``                                  (Eq. (4)),
   computed from the thin SVD of the ``P x n`` gradient matrix:
   ``G / sqrt(P) = U S V^T`` gives ``Lambda = S^2`` (C has rank <= P);
5. ``beta_r = V_r Lambda~_r``, ``Lambda~ = Lambda / (tr(Lambda)/n + eps)``
                                                                  (Eq. (5));
6. ``x_rj <- x_rj + sigma beta_r eta_rj``, ``eta ~ N(0, I)``    (Algorithm 1, Update Particles).

PFO is the same filter with ``beta = I``. The perturbation covariance of GC-PFO
is ``sigma^2 V Lambda~^2 V^T``.

Choices the paper leaves open, each an option (defaults = the literal reading;
the four string choices are read at run time from bools in the state, ``SWITCHES``,
so every combination shares one compiled ``ask``/``tell``):

* ``kappa`` (default 5.0): annealing rate.
* ``cov_from``: ``"resampled"`` (default; Algorithm 1 computes C after the
  resampling step, from the resampled particles' gradients, duplicates
  included) or ``"evaluated"`` (all P gradients as evaluated).
* ``loss_scaling``: ``"raw"`` (default: ``exp(-L / tau)`` on the raw losses) or
  ``"standardize"`` (losses standardised within each region first, over its
  finite entries; raw loss scales differ by orders of magnitude between tasks).
* initialisation: region means uniform in ``[-init_scale, init_scale]^n``
  (paper: sigma = 0.5), particles ``mean + init_spread * eta`` (default
  ``init_spread = sigma``), kept in the box.
* ``bounds``: ``"clip"`` (default) clips particles to the box after each move;
  ``"evaluate-clipped"`` keeps them where they land and evaluates them clipped.
* ``grad_norm``: ``"raw"`` (default: C from the gradients as evaluated) or
  ``"unit"`` (each gradient divided by its norm before C is formed, so one
  exploding gradient of a chaotic rollout cannot set C alone; zero gradients
  stay zero). Not in the paper; the study measures both.
* ``eps`` (default 1e-8) in Lambda~.
* ``zero_grad``: a region whose gradients are all zero (every particle
  diverged, or a flat landscape) has ``C = 0`` and ``beta = 0``, so under the
  literal ``"keep"`` (default) it never moves again; ``"isotropic"`` gives such
  a region PFO's isotropic step instead. Either way the diagnostics count it
  as frozen.

Options beyond the paper (codescape's own; each documented in :mod:`codescape.optim.guidance`):
``step``, ``grad_norm="clip"``, ``shrinkage``, ``grad_step``, ``trust``, ``dead``, and round two's
``chaos_trust``, ``selection_cov`` and ``momentum``. Each compiles into the program only when set
(on/off is a static choice, the value is read from the state), so that with every default the
program is the literal algorithm's, bit for bit.

Diagnostics (recorded per region at every ``tell``, no behaviour change):
distinct survivors of the resampling, ED of ``C`` (from its eigenvalues, as
the analysis), the largest normalised eigenvalue ``max Lambda~`` (up to ``n``
for rank-1 ``C``), the RMS step length ``sigma |beta eta|`` in box units, the
fraction of coordinates on (or beyond) the bounds after the move, and whether
the region was frozen (all gradients zero).

Failures never poison the filter: non-finite losses count as ``+inf``
(probability zero unless the whole region failed, then uniform) and their
gradients as zeros, so they add nothing to C.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import jax
import jax.numpy as jnp

from . import guidance
from .base import Algorithm
from .registry import register
from .covariance import bias, clip_factor, gradient_eigenpairs, pow2_scale
from .resampling import resampling_probabilities, temperature

__all__ = [
    "GCPFO",
    "PFO",
    "PFOState",
    "temperature",
    "resampling_probabilities",
    "bias",
    "gradient_eigenpairs",
    "DIAGNOSTICS",
]

COV_FROM = ("resampled", "evaluated")
LOSS_SCALING = ("raw", "standardize")
ZERO_GRAD = ("keep", "isotropic")
GRAD_NORM = ("raw", "unit", "clip")
STEP = ("literal", "sqrt")
DEAD = ("keep", "reseed")
#: the choices read at run time from a bool in ``state.hp``: (field, value, the bool's name);
#: ``grad_norm="clip"`` and the options beyond the paper are compiled in instead
SWITCHES = (("cov_from", "resampled", "cov_resampled"), ("loss_scaling", "standardize", "loss_standardize"),
            ("grad_norm", "unit", "grad_unit"), ("zero_grad", "isotropic", "zero_isotropic"))

#: round two's options beyond the paper (``optim/guidance.py``): on when above 0, compiled in only then
OPTIONS = ("chaos_trust", "selection_cov", "momentum")

#: per-region diagnostics recorded at every ``tell`` (:meth:`GCPFO.diagnostics`)
DIAGNOSTICS = ("survivors", "ed", "lam_max", "step_rms", "on_bounds", "frozen", "nonfinite", "reseeded", "trust")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PFOState:
    """Particle filter state.

    Attributes:
      x: ``(R, P, n)`` particles (the candidates of the next ``ask``).
      iteration: iterations told so far in this (re)start.
      hp: numeric hyperparameters, and the planned ``iterations`` of the schedules.
      morph: ``(n,)`` bool morphology mask (used by the no-P3 ablation).
      key: PRNG key for resampling and moves, split at every ``tell``.
      diag: per-region diagnostics of the last ``tell``, each ``(R,)`` (:meth:`GCPFO.diagnostics`).
      extra: what the options beyond the paper carry (empty for the literal algorithm): ``cov``
        ``(R, n)`` (``selection_cov``), ``m``, ``v`` ``(R, P, n)``, ``count`` ``(R, P)`` (``momentum``).
    """

    x: jax.Array
    iteration: jax.Array
    hp: dict
    morph: jax.Array
    key: jax.Array
    diag: dict
    extra: dict


@register
@dataclass(frozen=True)
class GCPFO(Algorithm):
    """Gradient Covariance Particle Filter Optimisation (Algorithm 1).

    Attributes:
      particles: particles per region ``P`` (regions ``R = population / P``).
      sigma: step size in box units.
      kappa: annealing rate of the temperature.
      eps: the epsilon of Eq. (5).
      init_spread: spread of the particles around their region mean at start
        (None: ``sigma``).
      cov_from, loss_scaling, zero_grad, grad_norm: see the module docstring.
      step, shrinkage, grad_step, trust, dead: codescape's options beyond the
        paper (module docstring); the defaults are the literal algorithm.
    """

    name: ClassVar[str] = "gc-pfo"
    role: ClassVar[str] = "method"
    label: ClassVar[str] = "GC-PFO"
    colour: ClassVar[str] = "tab:red"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 0
    uses_grad: ClassVar[bool] = True
    numeric: ClassVar[tuple[str, ...]] = ("sigma", "kappa", "eps", "init_spread", "shrinkage", "grad_step", "trust",
                                          "chaos_trust", "selection_cov", "momentum")

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """One setting, the paper's: the scale's particles per region and sigma (paper: 50, 0.2)."""
        return [({"particles": scale.particles, "sigma": scale.sigma}, scale.population.get(task))]
    reads_iterations: ClassVar[bool] = False  # the schedules read state.hp["iterations"]

    particles: int = 50
    sigma: float = 0.2
    kappa: float = 5.0
    eps: float = 1e-8
    init_spread: float | None = None
    cov_from: str = "resampled"
    loss_scaling: str = "raw"
    zero_grad: str = "keep"
    grad_norm: str = "raw"
    step: str = "literal"
    shrinkage: float = 0.0
    grad_step: float = 0.0
    trust: float | None = None
    dead: str = "keep"
    chaos_trust: float = 0.0
    selection_cov: float = 0.0
    momentum: float = 0.0

    @property
    def init_spread_value(self) -> float:
        return self.sigma if self.init_spread is None else self.init_spread

    def validate(self):
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")
        if self.kappa < 0:
            raise ValueError(f"kappa must be >= 0, got {self.kappa}")
        if self.eps < 0:
            raise ValueError(f"eps must be >= 0, got {self.eps}")
        if self.particles < 2:
            raise ValueError(f"particles (per region) must be >= 2, got {self.particles}")
        if self.population is not None and self.population % self.particles:
            raise ValueError(
                f"population ({self.population}) must be a multiple of particles per region ({self.particles})"
            )
        for k, valid in (("cov_from", COV_FROM), ("loss_scaling", LOSS_SCALING), ("zero_grad", ZERO_GRAD),
                         ("grad_norm", GRAD_NORM), ("step", STEP), ("dead", DEAD)):
            if getattr(self, k) not in valid:
                raise ValueError(f"{k} must be one of {valid}, got {getattr(self, k)!r}")
        if not 0 <= self.shrinkage <= 1:
            raise ValueError(f"shrinkage must lie in [0, 1] (the isotropic share of the step), got {self.shrinkage}")
        if not self.grad_step >= 0:
            raise ValueError(f"grad_step must be >= 0 (0: off), got {self.grad_step}")
        if not self.uses_grad and self.grad_step:
            raise ValueError(f"{self.name} uses no gradients: grad_step must be 0, got {self.grad_step}")
        if self.trust is not None and not self.trust > 0:
            raise ValueError(f"trust must be > 0 (box units) or None (off), got {self.trust}")
        if not (self.chaos_trust >= 0 and self.momentum >= 0 and 0 <= self.selection_cov <= 1):
            raise ValueError("chaos_trust and momentum must be >= 0 and selection_cov in [0, 1] (0: off); got "
                             f"{self.chaos_trust}, {self.momentum}, {self.selection_cov}")
        if not self.uses_grad and (self.chaos_trust or self.momentum):
            raise ValueError(f"{self.name} uses no gradients: chaos_trust and momentum must be 0")

    def population_for(self, dim: int) -> int:
        """Where a task fixes none: 5 regions of ``particles`` (the paper's Locomotion_84, 250 = 5 x 50)."""
        return 5 * int(self.particles)

    @property
    def regions(self) -> int:
        return self.require("population") // self.particles

    def hp(self, dtype=jnp.float32):
        return {
            "sigma": jnp.asarray(self.sigma, dtype),
            "kappa": jnp.asarray(self.kappa, dtype),
            "eps": jnp.asarray(self.eps, dtype),
            "init_spread": jnp.asarray(self.init_spread_value, dtype),
            **{k: jnp.asarray(getattr(self, k), dtype) for k in ("shrinkage", "grad_step", *OPTIONS) if getattr(self, k)},
            **({"trust": jnp.asarray(self.trust, dtype)} if self.trust is not None else {}),
            # the planned iterations of the schedules (Algorithm 1's tau_i, the no-P2 k_i): in the
            # state, not the compiled program, so that every budget and restart shares one program
            "iterations": jnp.asarray(self.require("iterations"), dtype),
            # the readings (cov_from, loss_scaling, grad_norm, zero_grad) as switches in the state,
            # so that every reading shares one program (the study runs all of them)
            **{name: jnp.asarray(getattr(self, k) == v) for k, v, name in SWITCHES},
        }

    def static(self) -> "GCPFO":
        s = dataclasses.replace(super().static(), **{k: getattr(GCPFO, k) for k, _, _ in SWITCHES})
        # the options beyond the paper: whether each is on is part of the program, its value is not
        return dataclasses.replace(s, grad_norm="clip" if self.grad_norm == "clip" else s.grad_norm,
                                   shrinkage=float(self.shrinkage > 0), grad_step=float(self.grad_step > 0),
                                   trust=None if self.trust is None else 1.0,
                                   **{k: float(getattr(self, k) > 0) for k in OPTIONS})

    def init(self, key, dim: int, morphology=None) -> PFOState:
        key, k_mean, k_x = jax.random.split(key, 3)
        R, P = self.regions, self.particles
        hp = self.hp()
        means = self.uniform_start(k_mean, (R, 1, dim))
        x = means + hp["init_spread"] * jax.random.normal(k_x, (R, P, dim))
        morph = jnp.zeros(dim, bool) if morphology is None else jnp.asarray(morphology, bool)
        diag = {k: jnp.zeros((R,), jnp.float32) for k in self.diagnostic_names}
        extra = {"cov": jnp.ones((R, dim), x.dtype)} if self.selection_cov else {}
        if self.momentum:
            extra.update(m=jnp.zeros_like(x), v=jnp.zeros_like(x), count=jnp.zeros((R, P), jnp.int32))
        return PFOState(x=self.keep(x), iteration=jnp.asarray(0, jnp.int32), hp=hp, morph=morph, key=key, diag=diag,
                        extra=extra)

    @property
    def diagnostic_names(self) -> tuple[str, ...]:
        """``DIAGNOSTICS``; without gradients (PFO) there is no ``C``, so no ``ed`` or ``lam_max``."""
        drop = {"reseeded"} if self.dead == "keep" else set()
        drop |= set() if self.uses_grad else {"ed", "lam_max"}
        drop |= set() if self.chaos_trust else {"trust"}
        return tuple(k for k in DIAGNOSTICS if k not in drop)

    def diagnostics(self, state: PFOState) -> dict:
        """Per-region diagnostics of the last ``tell``: ``{name: (R,)}`` (``DIAGNOSTICS``)."""
        return state.diag

    def ask(self, key, state: PFOState):
        R, P, n = state.x.shape
        return state.x.reshape(R * P, n), state

    # the search direction of one region: (n, k) matrix B with step sigma * B @ eta; ``eps`` is
    # Eq. (5)'s epsilon in the units of the region's (scaled) gradients
    def directions(self, lam, V, i, state: PFOState, eps):
        return bias(lam, V, V.shape[0], eps, sqrt=self.step == "sqrt")

    def step_mask(self, key, state: PFOState, shape):
        """Multiplicative mask on the steps (all ones except in the no-P3 ablation)."""
        return None

    def tell(self, state: PFOState, X, losses, grads) -> PFOState:
        R, P, n = state.x.shape
        X = X.reshape(R, P, n)
        L = jnp.where(jnp.isfinite(losses), losses, jnp.inf).reshape(R, P)
        i = state.iteration
        key, k_res, k_eta, k_mask = jax.random.split(state.key, 4)

        hp = state.hp
        # Algorithm 1, Resample: p_rj ∝ exp(-L_rj / tau_i)
        tau = temperature(i.astype(L.dtype), hp["iterations"], hp["kappa"])
        probs = resampling_probabilities(L, tau, hp["loss_standardize"])  # (R, P)
        idx = jax.vmap(lambda k, p: jax.random.choice(k, P, (P,), p=p))(jax.random.split(k_res, R), probs)
        x_res = jnp.take_along_axis(X, idx[..., None], axis=1)  # (R, P, n)

        eps, extra, w = hp["eps"], dict(state.extra), None
        if self.selection_cov:  # the regions' diagonal covariances learned from this selection
            extra["cov"] = guidance.selection_covariance(state.extra["cov"], X, x_res, hp["sigma"], hp["selection_cov"])
        if self.uses_grad:
            G = grads.reshape(R, P, n)
            # a gradient with any non-finite entry, or of a non-finite loss, is missing: it adds nothing to C
            G = jnp.where((jnp.isfinite(L) & jnp.all(jnp.isfinite(G), axis=2))[..., None], G, 0.0)
            if self.momentum:
                G_own = jnp.take_along_axis(G, idx[..., None], axis=1)  # each survivor's own gradient, unscaled
                extra["m"], extra["v"], extra["count"], adam = guidance.adam_moments(
                    state.extra["m"], state.extra["v"], state.extra["count"], G_own, idx)
            # each region divided by the power of two at its largest entry before the norm and the SVD,
            # so that neither overflows; exact (the same numbers) wherever nothing overflowed, with eps
            # scaled alike under the raw reading
            scale = pow2_scale(jnp.max(jnp.abs(G), axis=(1, 2)))  # (R,)
            G = G / scale[:, None, None]
            if self.chaos_trust:
                w = guidance.trust_weight(G, hp)  # (R,)
            norm = jnp.linalg.norm(G, axis=2, keepdims=True)
            G = jnp.where(hp["grad_unit"], G / jnp.where(norm > 0, norm, 1.0), G)
            if self.grad_norm == "clip":
                G = G * clip_factor(norm)
            if self.grad_step:
                drift = guidance.drift(G, idx, hp, n)
            eps = jnp.where(hp["grad_unit"], eps, eps / scale / scale)  # (R,)
            G = jnp.where(hp["cov_resampled"], jnp.take_along_axis(G, idx[..., None], axis=1), G)
            # Algorithm 1, Identify Task-Relevant Dimensions: Eqs. (3), (4), (5) per region
            lam, V = jax.vmap(gradient_eigenpairs)(G)  # (R, k), (R, n, k)
            B = jax.vmap(lambda l, v, e: self.directions(l, v, i, state, e))(lam, V, eps)  # (R, n, k)
            eta = jax.random.normal(k_eta, (R, P, B.shape[-1]), X.dtype)
            step = jnp.einsum("rnk,rpk->rpn", B, eta)
            frozen = jnp.all(G == 0, axis=(1, 2))  # (R,)
            iso = self.isotropic(jax.random.fold_in(k_eta, 1), (R, P, n), X.dtype, extra)
            step = jnp.where(hp["zero_isotropic"] & frozen[:, None, None], iso, step)
            if self.shrinkage:
                a = hp["shrinkage"]
                step = jnp.sqrt(1 - a) * step + jnp.sqrt(a) * iso
            if w is not None:  # the gradients' share of the step: as far as the region trusts them
                step = jnp.sqrt(w)[:, None, None] * step + jnp.sqrt(1 - w)[:, None, None] * iso
            dead = frozen
            total = jnp.sum(lam, axis=1)
            p = lam / jnp.where(total > 0, total, 1.0)[:, None]
            ed = jnp.where(total > 0, jnp.exp(-jnp.sum(jnp.where(p > 0, p * jnp.log(jnp.where(p > 0, p, 1.0)), 0.0), axis=1)), 0.0)
            lam_max = lam[:, 0] / (total / n + eps)
        else:
            step = iso = self.isotropic(k_eta, (R, P, n), X.dtype, extra)
            frozen = jnp.zeros((R,), bool)
            dead = ~jnp.any(jnp.isfinite(L), axis=1)
            ed = lam_max = None
        mask = self.step_mask(k_mask, state, (R, P, n))
        if mask is not None:
            step = step * mask
        if self.dead == "reseed":  # a dead region restarts from the P best particles, with isotropic steps
            best = X.reshape(R * P, n)[jnp.argsort(L.reshape(R * P), stable=True)[:P]]
            x_res = jnp.where(dead[:, None, None], best[None], x_res)
            step = jnp.where(dead[:, None, None], iso, step)
        trust = 1.0 if w is None else w[:, None, None]
        if self.grad_step:
            step = step + jnp.where(dead[:, None, None], 0.0, trust * drift) / hp["sigma"]
        if self.momentum:
            step = step - jnp.where(dead[:, None, None], 0.0, trust * hp["momentum"] * adam) / hp["sigma"]
        if self.trust is not None:  # a move at most trust long: step * sigma scaled down to it
            size = hp["sigma"] * jnp.linalg.norm(step, axis=2, keepdims=True)
            step = jnp.where(size > hp["trust"], step * (hp["trust"] / jnp.where(size > 0, size, 1.0)), step)
        # a move that is not finite everywhere is not taken: the particle stays where it was resampled
        x_new = x_res + state.hp["sigma"] * step  # Algorithm 1, Update: x <- x + sigma beta eta
        bad = ~jnp.all(jnp.isfinite(x_new), axis=2)  # (R, P)
        step = jnp.where(bad[..., None], 0.0, step)
        kept = self.keep(jnp.where(bad[..., None], x_res, x_new))
        diag = {
            "survivors": jax.vmap(lambda ix: jnp.sum(jnp.zeros(P, X.dtype).at[ix].set(1.0)))(idx),
            "ed": ed,
            "lam_max": lam_max,
            "step_rms": jnp.sqrt(jnp.mean(jnp.sum((state.hp["sigma"] * step) ** 2, axis=2), axis=1)),
            "on_bounds": jnp.mean(jnp.abs(kept) >= 1.0, axis=(1, 2)),
            "frozen": frozen,
            "nonfinite": jnp.sum(bad, axis=1),
            "reseeded": dead if self.dead == "reseed" else None,
            "trust": w,
        }
        diag = {k: v.astype(jnp.float32) for k, v in diag.items() if k in self.diagnostic_names}
        return PFOState(x=kept, iteration=i + 1, hp=state.hp, morph=state.morph, key=key, diag=diag, extra=extra)

    def isotropic(self, key, shape, dtype, extra):
        """``N(0, I)`` steps, shaped by the regions' learned diagonal covariance with ``selection_cov``."""
        eta = jax.random.normal(key, shape, dtype)
        return eta * jnp.sqrt(extra["cov"])[:, None, :] if self.selection_cov else eta


@register
@dataclass(frozen=True)
class PFO(GCPFO):
    """Particle Filter Optimisation: GC-PFO with ``beta = I`` (isotropic steps)."""

    name: ClassVar[str] = "pfo"
    role: ClassVar[str] = "ablation"
    label: ClassVar[str] = "PFO"
    colour: ClassVar[str] = "tab:orange"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 1
    uses_grad: ClassVar[bool] = False
