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
``step`` (the direction step's geometry, a static choice) and the terms ``grad_norm="clip"``,
``shrinkage``, ``grad_step``, ``trust``, ``dead="reseed"``, ``chaos_trust``, ``selection_cov`` and
``momentum``. ``tell`` is a fixed pipeline (resample, :meth:`GCPFO.search`, the ablations' mask, the
move) and each term that is on acts at the stages it names (``guidance.STAGES``); on/off is part of
the program, a value is read from the state, so that with every default the program is the literal
algorithm's, bit for bit. PFO overrides :meth:`GCPFO.search` (isotropic steps), the ablations
``directions`` and ``step_mask``.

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
from .covariance import bias, gradient_eigenpairs, pow2_scale
from .pfo_options import OPTIONS, SWITCHES, check_options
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
    "SWITCHES",
    "OPTIONS",
]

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
    reads_iterations: ClassVar[bool] = False  # the schedules read state.hp["iterations"]

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """One setting, the paper's: the scale's particles per region and sigma (paper: 50, 0.2)."""
        return [({"particles": scale.particles, "sigma": scale.sigma}, scale.population.get(task))]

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
        check_options(self)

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
            **{k: jnp.asarray(getattr(self, k), dtype) for k in OPTIONS if getattr(self, k)},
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
        extra = {k: v for term in self.terms for k, v in term.carry(x).items()}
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

    @property
    def terms(self) -> tuple:
        """The options beyond the paper that are on, in the order they act (``guidance.TERMS``)."""
        return tuple(T() for T in guidance.TERMS if T.on(self))

    def tell(self, state: PFOState, X, losses, grads) -> PFOState:
        """One iteration of Algorithm 1 as a fixed pipeline: resample, then the search step
        (:meth:`search`: Eqs. (3)-(5) and the step along ``beta``), the ablations' mask, the move;
        each option on is a term at the stages it acts in (``guidance.STAGES``)."""
        R, P, n = state.x.shape
        X = X.reshape(R, P, n)
        L = jnp.where(jnp.isfinite(losses), losses, jnp.inf).reshape(R, P)
        key, k_res, k_eta, k_mask = jax.random.split(state.key, 4)
        hp, terms = state.hp, self.terms
        # Algorithm 1, Resample: p_rj ∝ exp(-L_rj / tau_i)
        tau = temperature(state.iteration.astype(L.dtype), hp["iterations"], hp["kappa"])
        probs = resampling_probabilities(L, tau, hp["loss_standardize"])  # (R, P)
        idx = jax.vmap(lambda k, p: jax.random.choice(k, P, (P,), p=p))(jax.random.split(k_res, R), probs)
        t = guidance.Tell(X=X, L=L, idx=idx, x_res=jnp.take_along_axis(X, idx[..., None], axis=1), hp=hp,
                          extra=dict(state.extra), w=None, ed=None, lam_max=None)
        t = guidance.run_stage(terms, "learn", t)
        t = self.search(state, t, grads, k_eta, terms)
        mask = self.step_mask(k_mask, state, (R, P, n))
        if mask is not None:
            t.step = t.step * mask
        t = guidance.run_stage(terms, "move", t)
        return self.moved(state, t, key)

    def search(self, state: PFOState, t, grads, key, terms):
        """Algorithm 1, Identify Task-Relevant Dimensions and the step along them: Eqs. (3), (4),
        (5) per region from its gradients, ``step = beta eta``; sets ``step``, ``iso`` (an isotropic
        step), ``frozen`` and ``dead`` (all gradients zero) and the diagnostics ``ed``, ``lam_max``."""
        R, P, n = t.X.shape
        G = grads.reshape(R, P, n)
        # a gradient with any non-finite entry, or of a non-finite loss, is missing: it adds nothing to C
        t.G = jnp.where((jnp.isfinite(t.L) & jnp.all(jnp.isfinite(G), axis=2))[..., None], G, 0.0)
        t = guidance.run_stage(terms, "raw", t)
        # each region divided by the power of two at its largest entry before the norm and the SVD,
        # so that neither overflows; exact (the same numbers) wherever nothing overflowed, with eps
        # scaled alike under the raw reading
        scale = pow2_scale(jnp.max(jnp.abs(t.G), axis=(1, 2)))  # (R,)
        t.G = t.G / scale[:, None, None]
        t = guidance.run_stage(terms, "scaled", t)
        t.norm = jnp.linalg.norm(t.G, axis=2, keepdims=True)
        t.G = jnp.where(t.hp["grad_unit"], t.G / jnp.where(t.norm > 0, t.norm, 1.0), t.G)
        t = guidance.run_stage(terms, "normed", t)
        eps = jnp.where(t.hp["grad_unit"], t.hp["eps"], t.hp["eps"] / scale / scale)  # (R,)
        G = jnp.where(t.hp["cov_resampled"], jnp.take_along_axis(t.G, t.idx[..., None], axis=1), t.G)
        lam, V = jax.vmap(gradient_eigenpairs)(G)  # (R, k), (R, n, k)
        B = jax.vmap(lambda l, v, e: self.directions(l, v, state.iteration, state, e))(lam, V, eps)  # (R, n, k)
        eta = jax.random.normal(key, (R, P, B.shape[-1]), t.X.dtype)
        step = jnp.einsum("rnk,rpk->rpn", B, eta)
        t.frozen = t.dead = jnp.all(G == 0, axis=(1, 2))  # (R,)
        t.iso = self.isotropic(jax.random.fold_in(key, 1), (R, P, n), t.X.dtype, t.extra)
        t.step = jnp.where(t.hp["zero_isotropic"] & t.frozen[:, None, None], t.iso, step)
        t = guidance.run_stage(terms, "mix", t)
        total = jnp.sum(lam, axis=1)
        p = lam / jnp.where(total > 0, total, 1.0)[:, None]
        t.ed = jnp.where(total > 0, jnp.exp(-jnp.sum(jnp.where(p > 0, p * jnp.log(jnp.where(p > 0, p, 1.0)), 0.0),
                                                     axis=1)), 0.0)
        t.lam_max = lam[:, 0] / (total / n + eps)
        return t

    def moved(self, state: PFOState, t, key) -> PFOState:
        """Algorithm 1, Update: ``x <- x + sigma step``; a move that is not finite everywhere is not
        taken (the particle stays where it was resampled); the diagnostics of the tell."""
        R, P, n = t.X.shape
        x_new = t.x_res + state.hp["sigma"] * t.step
        bad = ~jnp.all(jnp.isfinite(x_new), axis=2)  # (R, P)
        step = jnp.where(bad[..., None], 0.0, t.step)
        kept = self.keep(jnp.where(bad[..., None], t.x_res, x_new))
        diag = {
            "survivors": jax.vmap(lambda ix: jnp.sum(jnp.zeros(P, t.X.dtype).at[ix].set(1.0)))(t.idx),
            "ed": t.ed,
            "lam_max": t.lam_max,
            "step_rms": jnp.sqrt(jnp.mean(jnp.sum((state.hp["sigma"] * step) ** 2, axis=2), axis=1)),
            "on_bounds": jnp.mean(jnp.abs(kept) >= 1.0, axis=(1, 2)),
            "frozen": t.frozen,
            "nonfinite": jnp.sum(bad, axis=1),
            "reseeded": t.dead if self.dead == "reseed" else None,
            "trust": t.w,
        }
        diag = {k: v.astype(jnp.float32) for k, v in diag.items() if k in self.diagnostic_names}
        return PFOState(x=kept, iteration=state.iteration + 1, hp=state.hp, morph=state.morph, key=key, diag=diag,
                        extra=t.extra)

    def isotropic(self, key, shape, dtype, extra):
        """``N(0, I)`` steps, shaped by the regions' learned diagonal covariance with ``selection_cov``."""
        eta = jax.random.normal(key, shape, dtype)
        return eta * jnp.sqrt(extra["cov"])[:, None, :] if "cov" in extra else eta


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

    def search(self, state: PFOState, t, grads, key, terms):
        """``beta = I``: every step isotropic; a region is dead when none of its losses is finite."""
        R, P, n = t.X.shape
        t.step = t.iso = self.isotropic(key, (R, P, n), t.X.dtype, t.extra)
        t.frozen = jnp.zeros((R,), bool)
        t.dead = ~jnp.any(jnp.isfinite(t.L), axis=1)
        return t
