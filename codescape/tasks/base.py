"""The task interface, user-defined tasks and the task registry."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

from .._devices import BatchedFn
from .space import DesignSpace

__all__ = ["Task", "custom", "register", "make", "names"]


class Task:
    """A co-design problem: minimise ``loss(x)`` over the box ``[-1, 1]^dim``.

    Subclasses implement ``_batch_loss(X)`` for ``X`` of shape ``(B, dim)``
    (pure and differentiable); everything else derives from it.

    Attributes:
      name: registry name.
      space: the :class:`DesignSpace`.
      config: the frozen configuration the task was built from (or None).
      worst_loss: the finite loss given to a failed (diverged) design, or None
        if the task never fails.
    """

    name: str
    space: DesignSpace
    config: Any = None
    worst_loss: float | None = None
    #: per-device batch granularity used by the batched paths
    batch_multiple: int = 1
    #: value-and-grad in sequential sub-batches of this many designs (0: one
    #: batch); bounds reverse-mode memory, costs nothing extra in compute
    vg_sub_batch: int = 0

    def _batch_loss(self, X):  # pragma: no cover - abstract
        raise NotImplementedError

    # ----------------------------------------------------------------- public
    @property
    def dim(self) -> int:
        return self.space.dim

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
        X = self._check_batch(X)
        if "_bl" not in self.__dict__:
            self._bl = BatchedFn(self._batch_loss, self.batch_multiple)
        return self._bl(X)

    def batch_value_and_grad(self, X):
        """``(losses (B,), grads (B, dim))`` for ``X`` of shape ``(B, dim)``.

        The fastest batched path, used by the optimisers: one jitted, sharded
        call; rows are independent, so the gradient of the summed loss is each
        row's own gradient. With ``vg_sub_batch`` set, each device runs its
        share in sequential sub-batches (``lax.map`` over value-and-grad calls,
        not differentiated through), so memory is that of one sub-batch.
        """
        X = self._check_batch(X)
        if "_bvg" not in self.__dict__:

            def block(X):
                def total(X):
                    losses = self._batch_loss(X)
                    return jnp.sum(losses), losses

                (_, losses), grads = jax.value_and_grad(total, has_aux=True)(X)
                return losses, grads

            def vg(X):
                sb, b = int(self.vg_sub_batch), X.shape[0]
                if not sb or b <= sb:
                    return block(X)
                n = -(-b // sb)
                Xp = jnp.concatenate([X, jnp.broadcast_to(X[:1], (n * sb - b, X.shape[1]))])
                losses, grads = jax.lax.map(block, Xp.reshape(n, sb, X.shape[1]))
                return losses.reshape(-1)[:b], grads.reshape(n * sb, -1)[:b]

            self._bvg = BatchedFn(vg, self.batch_multiple)
        return self._bvg(X)

    def rollout(self, x):
        """The trajectory of one design, for rendering and analysis (task-specific)."""
        raise NotImplementedError(f"{self.name} has no rollout")

    def _check_batch(self, X):
        X = jnp.asarray(X)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"{self.name}: designs must have shape (B, {self.dim}); got {X.shape}")
        if not jnp.issubdtype(X.dtype, jnp.floating):
            X = X.astype(jnp.result_type(float))
        return X

    def __repr__(self) -> str:
        return f"<Task {self.name} dim={self.dim}>"


class CustomTask(Task):
    """A user's own JAX loss as a task (see :func:`custom`)."""

    def __init__(self, loss: Callable, space: DesignSpace, name: str = "custom", worst_loss=None):
        if not callable(loss):
            raise TypeError("loss must be a callable x -> scalar")
        if not isinstance(space, DesignSpace):
            raise TypeError("space must be a codescape.tasks.DesignSpace")
        self._user_loss = loss
        self.space = space
        self.name = name
        self.worst_loss = worst_loss

    def _batch_loss(self, X):
        return jax.vmap(self._user_loss)(X)


def custom(loss: Callable, space: DesignSpace, name: str = "custom", worst_loss=None) -> Task:
    """Wrap ``loss(x) -> scalar`` (``x`` of shape ``(dim,)`` in ``[-1, 1]^dim``) as a task.

    ``loss`` must be a pure JAX function; it is vmapped for the batched paths.
    """
    return CustomTask(loss, space, name=name, worst_loss=worst_loss)


# ------------------------------------------------------------------ registry
_REGISTRY: dict[str, tuple[Callable[..., Task], type]] = {}


def register(name: str, factory: Callable[..., Task], config_cls: type):
    """Register ``factory(config) -> Task`` under ``name``; ``config_cls`` is a frozen dataclass."""
    _REGISTRY[name] = (factory, config_cls)


def names() -> list[str]:
    """Registered task names."""
    return sorted(_REGISTRY)


def config_keys(name: str) -> list[str]:
    return [f.name for f in dataclasses.fields(_get(name)[1])]


def _get(name: str):
    key = str(name).lower()
    if key not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(names())}")
    return _REGISTRY[key]


def make(name: str, **config) -> Task:
    """Build a registered task, overriding config fields (e.g. ``steps=200``).

    Raises:
      ValueError: for an unknown task or config key (the message lists the valid ones).
    """
    factory, cls = _get(name)
    valid = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(config) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown config key(s) {unknown} for task {name!r}; valid keys: {', '.join(valid)}"
        )
    cfg = cls(**{k: _coerce(valid[k], v) for k, v in config.items()})
    return factory(cfg)


def subconfig(config, cls):
    """``cls(**fields of config that cls also has)``: the engine config inside a flat task config."""
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: v for k, v in dataclasses.asdict(config).items() if k in names})


def _coerce(field: dataclasses.Field, value):
    """Coerce a string (from the CLI) to the field's declared type."""
    if not isinstance(value, str):
        return value
    typ = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", "")
    if typ == "bool":
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{field.name} takes true/false, got {value!r}")
    if typ == "int":
        return int(value)
    if typ == "float":
        return float(value)
    return value
