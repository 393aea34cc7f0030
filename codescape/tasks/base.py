"""The task interface, user-defined tasks and the task registry.

A task is a co-design problem: a design space (the normalised box
``[-1, 1]^dim`` and its morphology/control groups), a pure loss over it, a
rollout for rendering, and metadata the rest of the package reads instead of
testing task names (:class:`TaskInfo`). Tasks are immutable once built: to
change a setting, build a new one (``tasks.make(name, vg_sub_batch=10)``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..devices import BatchedFn
from .space import DesignSpace

__all__ = ["Task", "TaskInfo", "confirm", "custom"]


@dataclass(frozen=True)
class TaskInfo:
    """What the optimisers and the analysis need to know about a task.

    Attributes:
      population: default candidates per search iteration (the paper: 250 for
        Locomotion_84, 500 otherwise); None (a custom task's default): each algorithm's own
        rule for the dimension (``Algorithm.population_for``).
      region_samples: points per region of the landscape analysis (the paper's
        N; None: ``max(100, ceil(1.25 dim))``, more samples than dimensions).
      region_sigma: standard deviation of a region's Gaussian in box units.
      description: one line for listings.
      small: configuration overrides that make a small, quick version of the
        task (short horizon, few environments) for tests and smoke studies:
        ``tasks.make(name, **task.info.small)``.
    """

    population: int | None = None
    region_samples: int | None = None
    region_sigma: float = 0.2
    description: str = ""
    small: dict = field(default_factory=dict)


class Task:
    """A co-design problem: minimise ``loss(x)`` over the box ``[-1, 1]^dim``.

    Subclasses set the attributes below in ``__init__`` and implement
    ``_batch_loss(X)`` for ``X`` of shape ``(B, dim)`` (pure and
    differentiable); everything else derives from it. After the subclass's
    ``__init__`` the task is frozen: setting an attribute raises.

    Attributes:
      name: registry name.
      space: the :class:`DesignSpace`.
      config: the frozen configuration the task was built from (or None).
      info: the task's :class:`TaskInfo`.
      worst_loss: the finite loss given to a failed (diverged) design, or None
        if the task never fails.
      batch_multiple: per-device batch granularity of the batched paths.
      vg_sub_batch: value-and-grad in sequential sub-batches of this many
        designs per device (0: one batch); bounds reverse-mode memory.
      loss_sub_batch: the batched loss in sequential sub-batches of this many
        designs per device (0: one batch); a small batch keeps the engine's
        arrays in cache (manipulation: ``docs/performance.md``).
    """

    name: str
    space: DesignSpace
    config: Any = None
    info: TaskInfo = TaskInfo()
    worst_loss: float | None = None
    batch_multiple: int = 1
    vg_sub_batch: int = 0
    loss_sub_batch: int = 0

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        init = cls.__dict__.get("__init__")
        if init is None:
            return

        @functools.wraps(init)
        def frozen_init(self, *args, **kwargs):
            init(self, *args, **kwargs)
            if type(self).__init__ is frozen_init:  # the most derived __init__ freezes
                self._freeze()

        cls.__init__ = frozen_init

    def __setattr__(self, key, value):
        if self.__dict__.get("_frozen"):
            raise AttributeError(
                f"tasks are immutable: cannot set {key!r} on {self.name!r}; build a new task "
                f"(tasks.make(name, {key}=...)) instead"
            )
        object.__setattr__(self, key, value)

    def _freeze(self):
        object.__setattr__(self, "_bl", BatchedFn(self._loss_blocks, self.batch_multiple))
        object.__setattr__(self, "_bvg", BatchedFn(self._value_and_grad, self.batch_multiple))
        object.__setattr__(self, "_cache", {})
        object.__setattr__(self, "_frozen", True)

    def _cached(self, key, build: Callable):
        """A jitted helper built once per key (tasks are immutable, so it never goes stale)."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def _batch_loss(self, X):  # pragma: no cover - abstract
        raise NotImplementedError

    # ----------------------------------------------------------------- public
    @property
    def dim(self) -> int:
        return self.space.dim

    @property
    def time_step(self) -> float | None:
        """The simulation's time step (``config.physics.dt``), None for a task without one."""
        dt = getattr(getattr(self.config, "physics", None), "dt", None)
        return None if dt is None else float(dt)

    def loss(self, x):
        """Scalar loss of one design ``x`` of shape ``(dim,)`` in the box.

        Pure and jittable; ``jax.grad(task.loss)`` is the design gradient.
        """
        x = jnp.asarray(x)
        if x.shape != (self.dim,):
            raise ValueError(f"{self.name}: design must have shape ({self.dim},); got {x.shape}")
        return self._batch_loss(x[None])[0]

    def batch_loss(self, X):
        """Losses ``(B,)`` of designs ``X`` of shape ``(B, dim)``: jitted, sharded over devices."""
        return self._bl(self._check_batch(X))

    def batch_value_and_grad(self, X):
        """``(losses (B,), grads (B, dim))`` for ``X`` of shape ``(B, dim)``.

        The fastest batched path, used by the optimisers: one jitted, sharded
        call; rows are independent, so the gradient of the summed loss is each
        row's own gradient. With ``vg_sub_batch`` set, each device runs its
        share in sequential sub-batches (``lax.map`` over value-and-grad calls,
        not differentiated through), so memory is that of one sub-batch
        (``loss_sub_batch`` does the same for :meth:`batch_loss`).
        """
        return self._bvg(self._check_batch(X))

    def evaluator(self, with_grad: bool):
        """``X -> losses`` (or ``(losses, grads)``) for use inside another jitted
        program: the batched, device-sharded path of :meth:`batch_loss` /
        :meth:`batch_value_and_grad`, traceable (the compiled run loop uses it)."""
        return self._bvg.traced if with_grad else self._bl.traced

    def _loss_blocks(self, X):
        return _sub_batched(self._batch_loss, X, int(self.loss_sub_batch))

    def _value_and_grad(self, X):
        def block(X):
            def total(X):
                losses = self._batch_loss(X)
                return jnp.sum(losses), losses

            (_, losses), grads = jax.value_and_grad(total, has_aux=True)(X)
            return losses, grads

        return _sub_batched(block, X, int(self.vg_sub_batch))

    def confirm(self, X, chunk: int = 8) -> np.ndarray:
        """Float64 losses ``(B,)`` of designs ``X`` ``(B, dim)``, each evaluated alone.

        The canonical path for reported numbers: every design runs through the
        same compiled single-design program (``lax.map`` over batches of one,
        on one device) in float64, so its loss depends neither on the batch it
        was found in nor on the device count. The rows go through in calls of
        ``chunk`` (the last one padded), so every call, whatever its number of
        designs, reuses one compilation.
        """
        X = np.asarray(X, np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"{self.name}: designs must have shape (B, {self.dim}); got {X.shape}")
        b = X.shape[0]
        if b == 0:
            return np.zeros(0)
        bp = -(-b // chunk) * chunk
        Xp = np.concatenate([X, np.broadcast_to(X[:1], (bp - b, self.dim))])

        def build():
            return jax.jit(lambda X: jax.lax.map(lambda x: self._batch_loss(x[None])[0], X))

        with jax.enable_x64(True):
            fn = self._cached(("confirm", int(chunk)), build)
            out = [np.asarray(fn(jnp.asarray(Xp[i:i + chunk], jnp.float64)), np.float64) for i in range(0, bp, chunk)]
        return np.concatenate(out)[:b]

    def state_trajectory(self, x, every: int):
        """``(times, S)``: the simulated state of one design ``x`` ``(dim,)`` every ``every``
        steps, flattened to ``S`` ``(frames, m)``, ``times`` in steps; a pure JAX function of
        ``x`` (differentiable, forward mode included), for :mod:`codescape.analysis.chaos`."""
        raise NotImplementedError(f"{self.name} has no state trajectory")

    def rollout(self, x, frames: int | None = None):
        """The trajectory of one design, for rendering and analysis (task-specific).

        ``frames``: about this many frames (None: every step).
        """
        raise NotImplementedError(f"{self.name} has no rollout")

    @property
    def region_samples(self) -> int:
        """Points per region of the landscape analysis (:class:`TaskInfo`)."""
        n = self.info.region_samples
        return int(n) if n else max(100, math.ceil(1.25 * self.dim))

    def _check_batch(self, X):
        X = jnp.asarray(X)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"{self.name}: designs must have shape (B, {self.dim}); got {X.shape}")
        if not jnp.issubdtype(X.dtype, jnp.floating):
            X = X.astype(jnp.result_type(float))
        return X

    def _check_design(self, x):
        x = jnp.asarray(x)
        if x.shape != (self.dim,):
            raise ValueError(f"{self.name}: design must have shape ({self.dim},); got {x.shape}")
        return x

    def __repr__(self) -> str:
        return f"<Task {self.name} dim={self.dim}>"


def confirm(task: Task, X) -> np.ndarray:
    """Float64 losses of designs ``X`` ``(B, dim)`` of ``task``, each evaluated alone
    through one canonical single-design path (:meth:`Task.confirm`)."""
    return task.confirm(X)


#: what a custom task's loss receives: the normalised box, or the space's physical units
UNITS = ("box", "physical")


class CustomTask(Task):
    """A user's own JAX loss as a task (see :func:`custom`)."""

    def __init__(self, loss: Callable, space: DesignSpace, name: str = "custom", worst_loss=None,
                 info: TaskInfo | None = None, units: str = "box"):
        if not callable(loss):
            raise TypeError("loss must be a callable x -> scalar")
        if not isinstance(space, DesignSpace):
            raise TypeError("space must be a codescape.tasks.DesignSpace")
        if units not in UNITS:
            raise ValueError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
        self._user_loss = loss
        self.units = units
        self.space = space
        self.name = name
        self.worst_loss = worst_loss
        self.info = info or TaskInfo()

    def _batch_loss(self, X):
        if self.units == "physical":
            X = self.space.to_physical(X)
        return jax.vmap(self._user_loss)(X)


def custom(loss: Callable, space: DesignSpace, name: str = "custom", worst_loss=None,
           info: TaskInfo | None = None, units: str = "box") -> Task:
    """Wrap ``loss(x) -> scalar`` as a task over ``space``.

    Every search in codescape works in the normalised box ``[-1, 1]^dim``, and a design it
    returns (``Result.best_x``, ``best.npz``) is in the box; ``space.to_physical(x)`` maps one
    to the space's units (``lower`` at -1, ``upper`` at +1). ``units`` says what ``loss``
    receives: ``"box"`` (default) the normalised ``x`` itself, ``"physical"`` the design in the
    space's units, ``space.to_physical(x)``, so a loss written in its own units is searched over
    ``[lower, upper]`` as written.

    ``loss`` must be a pure JAX function of one design ``(dim,)``; it is vmapped for the batched
    paths. ``info`` sets the defaults optimisers and the analysis use (:class:`TaskInfo`; its
    ``population`` is None by default, so each algorithm takes its own rule for ``dim``).

    Raises:
      ValueError: for ``units`` other than ``"box"`` or ``"physical"``.
    """
    return CustomTask(loss, space, name=name, worst_loss=worst_loss, info=info, units=units)


def _sub_batched(fn, X, sb: int):
    """``fn(X)`` for ``X`` ``(b, dim)`` in sequential sub-batches of ``sb`` rows (``lax.map``;
    the last one padded with copies of row 0); one call when ``sb`` is 0 or ``b <= sb``.
    ``fn`` returns arrays (or a tuple of them) with the batch leading."""
    b = X.shape[0]
    if not sb or b <= sb:
        return fn(X)
    n = -(-b // sb)
    Xp = jnp.concatenate([X, jnp.broadcast_to(X[:1], (n * sb - b, X.shape[1]))])
    out = jax.lax.map(fn, Xp.reshape(n, sb, X.shape[1]))
    return jax.tree_util.tree_map(lambda a: a.reshape((n * sb,) + a.shape[2:])[:b], out)
