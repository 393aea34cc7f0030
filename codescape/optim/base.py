"""One interface for every optimiser, and the registry.

Every algorithm is a frozen dataclass of *static* choices and numeric
hyperparameters, with three pure functions over an immutable state pytree::

    state = algo.init(key, dim)                       # one (re)start
    X, state = algo.ask(key, state)                   # (population, dim) candidates
    state = algo.tell(state, X, losses, grads)        # grads None unless uses_grad

Numeric hyperparameters (``sigma``, ``learning_rate``, ...) are copied into the
state by ``init`` and read from there by ``ask``/``tell``, so a sweep over them
reuses one compilation: :func:`jitted` caches the compiled ``ask``/``tell`` per
algorithm class and static fields only (:meth:`Algorithm.static`). An
algorithm may keep more in its state: GC-PFO keeps the planned ``iterations``
and its readings (``cov_from``, ...) there as well, so that every budget and
every reading shares one program.

Losses are minimised. A NaN loss is replaced by ``+inf`` before any algorithm
sees it (worst, never best), and a gradient with any non-finite entry by zeros.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from ..config import coerce

__all__ = ["Algorithm", "register", "make", "names", "hyperparameters", "jitted", "sanitize", "sanitized"]

BOUNDS = ("clip", "evaluate-clipped")


@dataclass(frozen=True)
class Algorithm:
    """Base class. Subclasses set ``name`` and ``uses_grad`` and list their
    numeric hyperparameters in ``numeric`` (read from ``state.hp`` when traced).

    Attributes:
      population: candidates per iteration. None (default): the run loop sets it
        from the task (``info.population``); a value set here is kept.
      iterations: planned iterations of this (re)start, for schedules. None
        (default): the run loop sets it from the budget; a value set here must
        equal the loop's plan, or the run raises and names it.
      bounds: ``"clip"`` (default): candidates are clipped to the box and the
        algorithm is told the clipped candidates (its state holds what was
        evaluated); ``"evaluate-clipped"``: the loss sees the clipped candidate
        but the algorithm keeps and is told its own unclipped sample.
      init_scale: starting points / distribution means are drawn uniformly from
        ``[-init_scale, init_scale]^n`` (paper: "uniformly sampling the
        co-design space with sigma = 0.5").
    """

    name: ClassVar[str] = "base"
    uses_grad: ClassVar[bool] = False
    numeric: ClassVar[tuple[str, ...]] = ()
    #: whether ``ask``/``tell`` read ``self.iterations``, so that each planned length compiles
    #: its own program (the safe default for a new algorithm). The built-in ones do not: GC-PFO's
    #: schedules read it from the state, and the others do not use it.
    reads_iterations: ClassVar[bool] = True

    population: int | None = None
    iterations: int | None = None
    bounds: str = "clip"
    init_scale: float = 0.5

    def __post_init__(self):
        for k in ("population", "iterations"):
            v = getattr(self, k)
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"{k} must be an integer >= 1, got {v!r}")
        if self.bounds not in BOUNDS:
            raise ValueError(f"bounds must be one of {BOUNDS}, got {self.bounds!r}")
        if not 0 < self.init_scale <= 1:
            raise ValueError(f"init_scale must lie in (0, 1], got {self.init_scale}")
        self.validate()

    def validate(self):
        """Check hyperparameters; raise ValueError naming the valid range."""

    def require(self, field_name: str) -> int:
        """``population`` or ``iterations``, which must be set by now."""
        v = getattr(self, field_name)
        if v is None:
            raise ValueError(f"{self.name}: {field_name} is not set; pass {field_name}=... "
                             "(codescape.optimize sets it from the task and the budget)")
        return int(v)

    def hp(self, dtype=jnp.float32) -> dict[str, jax.Array]:
        """The numeric hyperparameters as arrays (stored in the state)."""
        return {k: jnp.asarray(getattr(self, k), dtype) for k in self.numeric}

    def static(self) -> "Algorithm":
        """This algorithm with numeric fields (and ``iterations`` unless it ``reads_iterations``)
        at their defaults: the jit cache key."""
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.name in self.numeric}
        if not self.reads_iterations:
            defaults["iterations"] = Algorithm.iterations
        return dataclasses.replace(self, **defaults)

    # interface -------------------------------------------------------------
    def init(self, key, dim: int, morphology=None) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def ask(self, key, state) -> tuple[jax.Array, Any]:  # pragma: no cover
        raise NotImplementedError

    def tell(self, state, X, losses, grads) -> Any:  # pragma: no cover
        raise NotImplementedError

    def diagnostics(self, state) -> dict:
        """Per-region diagnostics of the last ``tell`` (``{name: (R,) array}``); none by default."""
        return {}

    def uniform_start(self, key, shape):
        return jax.random.uniform(key, shape, minval=-self.init_scale, maxval=self.init_scale)

    def keep(self, X):
        """Positions kept in the state under the bounds rule."""
        return jnp.clip(X, -1.0, 1.0) if self.bounds == "clip" else X


def sanitize(losses, grads=None):
    """NaN/inf losses -> +inf; a gradient with any non-finite entry (or of a non-finite
    loss) is missing: all zeros, never its finite entries alone."""
    finite = jnp.isfinite(losses)
    losses = jnp.where(finite, losses, jnp.inf)
    if grads is not None:
        ok = finite & jnp.all(jnp.isfinite(grads), axis=-1)
        grads = jnp.where(ok[:, None], grads, 0.0)
    return losses, grads


def sanitized(out, uses_grad: bool):
    """``(losses, grads)`` sanitised (:func:`sanitize`) from an evaluation's output:
    ``(losses, grads)`` for gradient methods, ``losses`` otherwise (grads None)."""
    return sanitize(*out) if uses_grad else sanitize(out, None)


_JIT: dict[tuple, Any] = {}


def jitted(algo: Algorithm, method: str):
    """The compiled ``algo.<method>``, shared by every algorithm equal up to numeric fields."""
    key = (type(algo), algo.static(), method)
    if key not in _JIT:
        _JIT[key] = jax.jit(getattr(algo.static(), method))
    return _JIT[key]


# ------------------------------------------------------------------ registry
_REGISTRY: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    _REGISTRY[cls.name] = cls
    return cls


def names() -> list[str]:
    """Registered algorithm names."""
    order = ["gc-pfo", "pfo", "gc-pfo-no-p2", "gc-pfo-no-p3", "gc-pfo+", "sgd", "adam", "cma-es", "ga"]
    return [n for n in order if n in _REGISTRY] + sorted(set(_REGISTRY) - set(order))


def hyperparameters(name: str) -> list[str]:
    """The settable fields of algorithm ``name``."""
    return [f.name for f in dataclasses.fields(_get(name))]


def _get(name: str) -> type[Algorithm]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(names())}")
    return _REGISTRY[name]


def make(name: str, **hparams) -> Algorithm:
    """Build algorithm ``name`` with hyperparameters (strings from the CLI are coerced)."""
    cls = _get(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(hparams) - set(fields))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for {name}; valid: {', '.join(fields)}")
    return cls(**{k: coerce(fields[k], v) for k, v in hparams.items()})
