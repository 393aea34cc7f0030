"""The peers the paper did not run, from evosax 0.3 (docs/your-algorithm.md): Guided ES,
Sep-CMA-ES and ASEBO. They join a study with ``codescape reproduce --algorithm NAME``.

* **Guided ES** (``guided-es``; Maheswaranathan et al., ICML 2019; evosax ``GuidedES``): an ES
  whose search distribution ``alpha I / n + (1 - alpha) U U^T / k`` (times ``sigma^2``) is
  stretched along the subspace ``U`` of the last ``k = subspace`` gradients, GC-PFO's P1 without
  particles. Each iteration's first candidate is the mean itself, evaluated with its gradient
  (one evaluation, counted in the budget; ``grad_rows = 1``); the other ``population - 1`` are
  antithetic samples, evaluated without one (the study's population is odd: an even one evaluates
  the mean once more, which teaches nothing). The gradient at the mean enters the subspace; the
  mean moves by an SGD step of ``learning_rate`` on the ES estimate (evosax's, its default rate
  1e-3 barely moves it on these tasks, so the study's grid spans three decades above it).
* **Sep-CMA-ES** (``sep-cma-es``; Ros & Hansen, PPSN 2008; evosax ``Sep_CMA_ES``): CMA-ES with a
  diagonal covariance, the same wrapper as codescape's CMA-ES (``sigma`` its initial step size).
* **ASEBO** (``asebo``; Choromanski et al., NeurIPS 2019; evosax ``ASEBO``): an ES that learns
  the active subspace of its own last ``k`` gradient estimates (no true gradients) and samples
  from ``alpha I / n + (1 - alpha) U U^T / k``, ``alpha`` adapted each iteration; the mean moves
  by an Adam step of ``learning_rate`` on the normalised estimate.

``sigma`` is the samples' standard deviation in box units (Guided ES, ASEBO: held constant, as
evosax's default schedule holds it). Guided ES's and ASEBO's means are kept in the box under
``bounds="clip"`` (the samples are clipped for evaluation as every algorithm's). A non-finite
loss enters their ES estimates as the worst finite loss of its batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import optax
from evosax.algorithms import ASEBO as EvosaxASEBO
from evosax.algorithms import GuidedES as EvosaxGuidedES
from evosax.algorithms import Sep_CMA_ES

from .base import Algorithm
from .registry import register
from .evolution import CMAES, evosax_strategy

__all__ = ["GuidedES", "SepCMAES", "ASEBO", "PeerState"]

# one optimiser object each (evosax caches its compiled methods by the strategy object); the
# learning rate lives in the optimiser's state (inject_hyperparams), so that it is a numeric
# hyperparameter: a sweep over it shares one compilation
_SGD = optax.inject_hyperparams(optax.sgd)(learning_rate=1e-3)
_ADAM = optax.inject_hyperparams(optax.adam)(learning_rate=1e-3)


@register
@dataclass(frozen=True)
class SepCMAES(CMAES):
    """``evosax.algorithms.Sep_CMA_ES`` with ``std_init = sigma`` (module docstring)."""

    name: ClassVar[str] = "sep-cma-es"
    role: ClassVar[str] = "peer"
    label: ClassVar[str] = "Sep-CMA-ES"
    colour: ClassVar[str] = "navy"
    rank: ClassVar[float] = 11
    strategy: ClassVar[type] = Sep_CMA_ES


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PeerState:
    """Attributes: ``es`` the evosax state; ``params`` its params; ``key``; ``hp`` the numeric
    hyperparameters."""

    es: Any
    params: Any
    key: jax.Array
    hp: dict


def _spread(values, n: int) -> tuple:
    """``n`` values spread over ``values`` (log-spaced grids stay log-spaced), ends included."""
    values = tuple(values)
    idx = sorted({round(i * (len(values) - 1) / max(1, n - 1)) for i in range(n)})
    return tuple(values[i] for i in idx)


def _finite(losses):
    """Non-finite losses as the worst finite loss of the batch (0 if none): an ES estimate stays finite."""
    ok = jnp.isfinite(losses)
    worst = jnp.max(jnp.where(ok, losses, -jnp.inf))
    return jnp.where(ok, losses, jnp.where(jnp.isfinite(worst), worst, 0.0))


@dataclass(frozen=True)
class _SubspaceES(Algorithm):
    """The shared part of Guided ES and ASEBO: evosax's strategy with a constant ``sigma`` and an
    optax optimiser whose ``learning_rate`` lives in the state."""

    numeric: ClassVar[tuple[str, ...]] = ("sigma", "learning_rate")
    reads_iterations: ClassVar[bool] = False
    tuned: ClassVar[str | None] = "learning_rate"
    samples_offset: ClassVar[int] = 0  # candidates of each ask before the ES samples
    sigma: float = 0.2
    learning_rate: float = 1e-3
    subspace: int = 4

    def validate(self):
        if not self.sigma > 0 or not self.learning_rate > 0:
            raise ValueError(f"sigma and learning_rate must be > 0, got {self.sigma}, {self.learning_rate}")
        if int(self.subspace) != self.subspace or self.subspace < 1:
            raise ValueError(f"subspace must be an integer >= 1, got {self.subspace}")
        if self.population is not None and int(self.population) - self.samples_offset < 2:
            raise ValueError(f"{self.name}: population must be at least {self.samples_offset + 2} (the mean's evaluation "
                             "and one antithetic pair)" if self.samples_offset else
                             f"{self.name}: population must be at least 2 (one antithetic pair)")

    def population_for(self, dim: int) -> int:
        """CMA-ES's rule rounded up to whole antithetic pairs, plus the mean's evaluation (Guided ES)."""
        return self.samples_offset + 2 * -(-super().population_for(dim) // 2)

    def _samples(self) -> int:
        """The antithetic samples of each ask: the even part of the population past the mean; an
        odd remainder is one more evaluation of the mean (without a gradient), which teaches nothing."""
        return 2 * ((self.require("population") - self.samples_offset) // 2)

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """4 learning rates spread over the scale's (paper: 1e-3, 1e-2, 0.1, 1) x 2 sigmas (its first
        evolution sigma and the middle one: paper 0.1, 0.4) at one population: the scale's smaller
        evolution population (plus the mean's evaluation, Guided ES). The size of CMA-ES's grid."""
        lrs, sig = _spread(scale.learning_rates, 4), tuple(scale.evo_sigmas)
        sigmas = tuple(dict.fromkeys((sig[0], sig[len(sig) // 2])))
        pop = int(scale.evo_populations[task][0]) + cls.samples_offset
        return [({"learning_rate": float(lr), "sigma": float(s)}, pop) for s in sigmas for lr in lrs]

    def _es(self, dim):  # pragma: no cover - abstract
        raise NotImplementedError

    def init(self, key, dim: int, morphology=None) -> PeerState:
        es = self._es(dim)
        k_mean, k_init, key = jax.random.split(key, 3)
        params = self._params(es)
        hp = self.hp()
        st = es.init(k_init, self.uniform_start(k_mean, (dim,)), params)
        opt = st.opt_state._replace(hyperparams={**st.opt_state.hyperparams, "learning_rate": hp["learning_rate"]})
        return PeerState(st.replace(std=hp["sigma"], opt_state=opt), params, key, hp)

    def _params(self, es):
        return es.default_params

    def _after_tell(self, st, state: PeerState, X, grads):
        mean = jnp.clip(st.mean, -1.0, 1.0) if self.bounds == "clip" else st.mean
        return st.replace(std=state.hp["sigma"], mean=mean)

    def ask(self, key, state: PeerState):
        es = self._es(state.es.mean.shape[0])
        X, st = es.ask(key, state.es, state.params)
        pad = self.require("population") - self.samples_offset - self._samples()
        mean = state.es.mean[None]
        X = jnp.concatenate([mean] * self.samples_offset + [X] + [mean] * pad)
        return X, PeerState(st, state.params, state.key, state.hp)

    def tell(self, state: PeerState, X, losses, grads) -> PeerState:
        es = self._es(X.shape[1])
        key, k = jax.random.split(state.key)
        j, n = self.samples_offset, self._samples()
        st, _ = es.tell(k, self.keep(X[j:j + n]), _finite(losses[j:j + n]), state.es, state.params)
        return PeerState(self._after_tell(st, state, X, grads), state.params, key, state.hp)


@register
@dataclass(frozen=True)
class GuidedES(_SubspaceES):
    """``evosax.algorithms.GuidedES`` fed the gradient at its mean (module docstring)."""

    name: ClassVar[str] = "guided-es"
    role: ClassVar[str] = "peer"
    label: ClassVar[str] = "Guided ES"
    colour: ClassVar[str] = "tab:gray"
    rank: ClassVar[float] = 10
    uses_grad: ClassVar[bool] = True
    grad_rows: ClassVar[int | None] = 1
    samples_offset: ClassVar[int] = 1
    alpha: float = 0.5

    def validate(self):
        super().validate()
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha must lie in (0, 1), got {self.alpha}")

    def _es(self, dim):
        return evosax_strategy(EvosaxGuidedES, self._samples(), dim, subspace_dims=int(self.subspace), optimizer=_SGD)

    def _params(self, es):
        return es.default_params.replace(alpha=jnp.asarray(self.alpha, jnp.float32))

    def _after_tell(self, st, state, X, grads):
        # the gradient at the mean (the first candidate) enters the subspace at the next ask
        return super()._after_tell(st, state, X, grads).replace(grad=grads[0])


@register
@dataclass(frozen=True)
class ASEBO(_SubspaceES):
    """``evosax.algorithms.ASEBO`` (module docstring)."""

    name: ClassVar[str] = "asebo"
    role: ClassVar[str] = "peer"
    label: ClassVar[str] = "ASEBO"
    colour: ClassVar[str] = "gold"
    rank: ClassVar[float] = 12

    def _es(self, dim):
        return evosax_strategy(EvosaxASEBO, self._samples(), dim, subspace_dims=int(self.subspace), optimizer=_ADAM)
