"""A complete co-design optimiser for codescape in a few dozen lines: random search around the
best design so far (docs/your-algorithm.md).

    codescape optimize --task locomotion_84 --algo examples.random_search:RandomSearch --set radius=0.2
    codescape reproduce --scale smoke --out runs/rs --algorithm examples.random_search:RandomSearch
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax
import jax.numpy as jnp

from codescape.optim import Algorithm


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class State:
    best_x: jax.Array     # (dim,) the best design told so far (a uniform random start before)
    best_loss: jax.Array  # its loss (inf before the first tell)
    hp: dict              # the numeric hyperparameters: a sweep over them shares one compilation


@dataclass(frozen=True)
class RandomSearch(Algorithm):
    """Each iteration draws ``population`` designs uniformly within ``radius`` (box units, per
    coordinate) of the best design so far, clipped to the box; no gradients."""

    name: ClassVar[str] = "random-search"
    uses_grad: ClassVar[bool] = False
    numeric: ClassVar[tuple[str, ...]] = ("radius",)
    reads_iterations: ClassVar[bool] = False
    # what the study needs to tune it: its grid on every scale, and the value extended past an edge
    tuning: ClassVar[dict] = {"*": {"radius": (0.1, 0.3)}}
    tuned: ClassVar[str | None] = "radius"

    radius: float = 0.3

    def validate(self):
        if not self.radius > 0:
            raise ValueError(f"radius must be > 0, got {self.radius}")

    def init(self, key, dim: int, morphology=None) -> State:
        return State(self.uniform_start(key, (dim,)), jnp.asarray(jnp.inf, jnp.float32), self.hp())

    def ask(self, key, state: State):
        n, dim = self.require("population"), state.best_x.shape[0]
        step = state.hp["radius"] * jax.random.uniform(key, (n, dim), minval=-1.0, maxval=1.0)
        return jnp.clip(state.best_x + step, -1.0, 1.0), state

    def tell(self, state: State, X, losses, grads) -> State:
        i = jnp.argmin(losses)
        better = losses[i] < state.best_loss
        return State(jnp.where(better, X[i], state.best_x), jnp.where(better, losses[i], state.best_loss), state.hp)
