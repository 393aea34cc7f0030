"""Evolutionary baselines from evosax 0.3: CMA-ES and a simple GA.

The distribution mean (CMA-ES) or the initial population's centre (GA) is drawn
uniformly from ``[-init_scale, init_scale]^n`` like the paper's other
baselines; ``sigma`` is CMA-ES's initial step size and the GA's mutation
standard deviation. evosax's own defaults stand otherwise ("the default elite
ratio", paper section "Benchmarks"), and they are, as used (evosax 0.3):

* **CMA-ES** (``CMA_ES``): elite ratio 0.5, so ``mu = population / 2``
  parents; log-rank recombination weights ``log((lambda + 1) / 2) - log(i)``
  with *negative* weights for the worse half (active CMA, evosax's
  ``use_negative_weights=True``); evosax's default learning rates and step-size
  damping.
* **GA** (``SimpleGA``): each generation draws every child's parent uniformly
  from the best half (elite ratio 0.5) of the population just evaluated and
  adds ``sigma * N(0, I)``; the crossover rate is 0, so a child is a mutated
  copy of one parent; there is **no elitism**: the new population replaces the
  old one entirely, and the best design can be lost (the run loop keeps the
  best seen). The GA's first population is ``centre + sigma * N(0, I)``.

``bounds`` decides what the algorithm learns from (see
:class:`~codescape.optim.base.Algorithm`): with ``"clip"`` it is told the
clipped candidates that were evaluated; with ``"evaluate-clipped"`` it is told
its own unclipped samples (CMA-ES's step size may then grow far beyond the box).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
from evosax.algorithms import CMA_ES, SimpleGA

from .base import Algorithm
from .registry import register

__all__ = ["CMAES", "GA", "EvoState", "evosax_strategy"]


def evosax_strategy(cls, population: int, dim: int, **kw):
    """One evosax object per configuration (``kw``: its constructor's other arguments, hashable)."""
    return _evosax_kw(cls, int(population), int(dim), tuple(sorted(kw.items())))


@functools.lru_cache(maxsize=64)
def _evosax_kw(cls, population: int, dim: int, kw: tuple):
    with jax.ensure_compile_time_eval():
        return cls(population_size=population, solution=jnp.zeros(dim), **dict(kw))


@functools.lru_cache(maxsize=64)
def _evosax(cls, population: int, dim: int, sigma: float | None = None):
    """One evosax object per configuration. evosax jits its methods with the object
    as a static argument (hashed by identity), so a fresh object per call compiled
    ``init`` again at every run start (0.12 s here, more than a CMA-ES iteration).
    Built eagerly (``ensure_compile_time_eval``) so that no tracer is cached."""
    with jax.ensure_compile_time_eval():
        if sigma is None:
            return cls(population_size=population, solution=jnp.zeros(dim))
        std = jnp.asarray(sigma, jnp.float32)
        return cls(population_size=population, solution=jnp.zeros(dim), std_schedule=lambda _: std)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EvoState:
    """Attributes: ``es`` evosax state; ``params`` evosax params; ``key``;
    ``generation`` told so far; ``x0`` ``(population, n)`` first candidates (GA)."""

    es: Any
    params: Any
    key: jax.Array
    generation: jax.Array
    x0: jax.Array


@dataclass(frozen=True)
class _Evosax(Algorithm):
    numeric: ClassVar[tuple[str, ...]] = ("sigma",)
    reads_iterations: ClassVar[bool] = False
    tuned: ClassVar[str | None] = "sigma"
    populations: ClassVar[str] = "evolution"
    sigma: float = 0.2

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """The scale's sigmas x its two evolution populations (paper: {0.1, 0.2, 0.4, 0.8} x 50 and
        250 on Locomotion_84, 50 and 500 otherwise)."""
        return [({"sigma": s}, int(p)) for s in scale.evo_sigmas for p in scale.evo_populations[task]]

    def validate(self):
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")


@register
@dataclass(frozen=True)
class CMAES(_Evosax):
    """``evosax.algorithms.CMA_ES`` with ``std_init = sigma``."""

    name: ClassVar[str] = "cma-es"
    role: ClassVar[str] = "baseline"
    label: ClassVar[str] = "CMA-ES"
    colour: ClassVar[str] = "tab:blue"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 8
    strategy: ClassVar[type] = CMA_ES  # evosax's class (Sep-CMA-ES, optim/peers.py, is the same wrapper)

    def _es(self, dim):
        return _evosax(self.strategy, self.require("population"), int(dim))

    def init(self, key, dim: int, morphology=None) -> EvoState:
        es = self._es(dim)
        k_mean, k_init, key = jax.random.split(key, 3)
        params = es.default_params.replace(std_init=jnp.asarray(self.sigma, jnp.float32))
        mean = self.uniform_start(k_mean, (dim,))
        state = es.init(k_init, mean, params)
        return EvoState(state, params, key, jnp.asarray(0, jnp.int32), jnp.zeros((0, dim)))

    def ask(self, key, state: EvoState):
        es = self._es(state.x0.shape[1])
        X, es_state = es.ask(key, state.es, state.params)
        return X, EvoState(es_state, state.params, state.key, state.generation, state.x0)

    def tell(self, state: EvoState, X, losses, grads) -> EvoState:
        es = self._es(X.shape[1])
        key, k = jax.random.split(state.key)
        es_state, _ = es.tell(k, self.keep(X), losses, state.es, state.params)
        return EvoState(es_state, state.params, key, state.generation + 1, state.x0)


@register
@dataclass(frozen=True)
class GA(_Evosax):
    """``evosax.algorithms.SimpleGA`` with a constant mutation std ``sigma``."""

    name: ClassVar[str] = "ga"
    role: ClassVar[str] = "baseline"
    label: ClassVar[str] = "GA"
    colour: ClassVar[str] = "tab:purple"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 9

    def _es(self, dim, sigma):
        return SimpleGA(population_size=self.require("population"), solution=jnp.zeros(dim), std_schedule=lambda _: sigma)

    def init(self, key, dim: int, morphology=None) -> EvoState:
        k_mean, k_pop, k_init, key = jax.random.split(key, 4)
        sigma = jnp.asarray(self.sigma, jnp.float32)
        pop = self.require("population")
        es = _evosax(SimpleGA, pop, int(dim), float(self.sigma))  # init runs eagerly: cached
        params = es.default_params
        centre = self.uniform_start(k_mean, (dim,))
        x0 = self.keep(centre + sigma * jax.random.normal(k_pop, (pop, dim)))
        # a placeholder evosax state of the right structure; replaced at the first tell
        es_state = es.init(k_init, x0, jnp.full((pop,), jnp.inf), params)
        return EvoState(es_state, {"evosax": params, "sigma": sigma}, key, jnp.asarray(0, jnp.int32), x0)

    def ask(self, key, state: EvoState):
        es = self._es(state.x0.shape[1], state.params["sigma"])
        X, es_state = es.ask(key, state.es, state.params["evosax"])
        X = jnp.where(state.generation == 0, state.x0, X)
        return X, EvoState(es_state, state.params, state.key, state.generation, state.x0)

    def tell(self, state: EvoState, X, losses, grads) -> EvoState:
        es = self._es(X.shape[1], state.params["sigma"])
        key, k = jax.random.split(state.key)
        Xk = self.keep(X)
        # evosax's init on the first generation's evaluated population, tell afterwards:
        # a cond, so that only one of them runs (under vmap it becomes a select: both run)
        es_state = jax.lax.cond(state.generation == 0,
                                lambda: es.init(k, Xk, losses, state.params["evosax"]),
                                lambda: es.tell(k, Xk, losses, state.es, state.params["evosax"])[0])
        return EvoState(es_state, state.params, key, state.generation + 1, state.x0)
