"""Gradient baselines from optax: SGD with momentum and Adam.

Each runs as a population of independent restarts: the ``population``
starting points are drawn uniformly from ``[-init_scale, init_scale]^n``
(paper: "uniformly sampling the co-design space with sigma = 0.5") and every
one follows its own gradient. optax's ``sgd`` and ``adam`` are elementwise, so
one transformation over the ``(population, n)`` array is exactly ``population``
independent optimisers (Adam's step count is shared, and equal for all).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import optax

from .base import Algorithm
from .registry import register

__all__ = ["SGD", "Adam", "GradState"]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GradState:
    """Attributes: ``x`` ``(population, n)`` current points; ``opt`` optax state; ``hp``."""

    x: jax.Array
    opt: Any
    hp: dict


@dataclass(frozen=True)
class _OptaxBaseline(Algorithm):
    uses_grad: ClassVar[bool] = True
    numeric: ClassVar[tuple[str, ...]] = ("learning_rate",)
    tuned: ClassVar[str | None] = "learning_rate"

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """The scale's learning rates (paper: 10, log-spaced over 1e-3..1) at its population."""
        return [({"learning_rate": lr}, scale.population.get(task)) for lr in scale.learning_rates]
    reads_iterations: ClassVar[bool] = False
    learning_rate: float = 0.01

    def validate(self):
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")

    def transform(self, hp) -> optax.GradientTransformation:  # pragma: no cover - abstract
        raise NotImplementedError

    def init(self, key, dim: int, morphology=None) -> GradState:
        hp = self.hp()
        x = self.uniform_start(key, (self.require("population"), dim))
        return GradState(x=x, opt=self.transform(hp).init(x), hp=hp)

    def ask(self, key, state: GradState):
        return state.x, state

    def tell(self, state: GradState, X, losses, grads) -> GradState:
        grads = jnp.where(jnp.isfinite(grads) & jnp.isfinite(losses)[:, None], grads, 0.0)
        tx = self.transform(state.hp)
        updates, opt = tx.update(grads, state.opt, X)
        return GradState(x=self.keep(optax.apply_updates(X, updates)), opt=opt, hp=state.hp)


@register
@dataclass(frozen=True)
class SGD(_OptaxBaseline):
    """``optax.sgd`` with momentum (default 0.9)."""

    name: ClassVar[str] = "sgd"
    role: ClassVar[str] = "baseline"
    label: ClassVar[str] = "SGD"
    colour: ClassVar[str] = "tab:green"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 6
    numeric: ClassVar[tuple[str, ...]] = ("learning_rate", "momentum")
    momentum: float = 0.9

    def validate(self):
        super().validate()
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum must lie in [0, 1), got {self.momentum}")

    def transform(self, hp):
        return optax.sgd(hp["learning_rate"], momentum=hp["momentum"])


@register
@dataclass(frozen=True)
class Adam(_OptaxBaseline):
    """``optax.adam`` with its default betas."""

    name: ClassVar[str] = "adam"
    role: ClassVar[str] = "baseline"
    label: ClassVar[str] = "Adam"
    colour: ClassVar[str] = "tab:olive"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 7

    def transform(self, hp):
        return optax.adam(hp["learning_rate"])
