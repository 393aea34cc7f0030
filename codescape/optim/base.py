"""One interface for every optimiser (the registry of them: ``registry.py``).

Every algorithm is a frozen dataclass of *static* choices and numeric
hyperparameters, with three pure functions over an immutable state pytree::

    state = algo.init(key, dim)                       # one (re)start (morphology=: see start)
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
import inspect
import itertools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp


__all__ = ["Algorithm", "jitted", "sanitize", "sanitized", "evaluation", "start", "ROLES", "IDENTITY", "BOUNDS"]

BOUNDS = ("clip", "evaluate-clipped")
#: an algorithm's role in a study (:attr:`Algorithm.role`): the paper's method, its ablations, codescape's
#: variants of it, the paper's baselines, the published peers codescape adds, and anyone else's
ROLES = ("method", "ablation", "variant", "baseline", "peer", "plug-in")
#: what a class declares of itself, not inherited (:meth:`Algorithm.__init_subclass__`)
IDENTITY = ("role", "label", "colour", "in_study", "rank")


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
    #: with ``uses_grad``: how many of the first candidates of each ``ask`` need a gradient (None:
    #: all of them); the rest are evaluated without one and told a zero gradient
    grad_rows: ClassVar[int | None] = None

    # who it is, for the study and its report (docs/your-algorithm.md) ----------
    # each class declares its own: a subclass that does not gets the defaults, not its parent's
    #: its role in a study, one of :data:`ROLES`
    role: ClassVar[str] = "plug-in"
    #: how the report names it (None: its ``name``)
    label: ClassVar[str | None] = None
    #: its colour in the report's figures (None: the plotting library's next)
    colour: ClassVar[str | None] = None
    #: whether every study runs it, beside those a scale or ``--algorithm`` adds
    in_study: ClassVar[bool] = False
    #: its place in every listing (:func:`names`, the report's tables): lower first, ties by name
    rank: ClassVar[float] = 1000.0

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for k in IDENTITY:
            if k not in cls.__dict__:
                setattr(cls, k, getattr(Algorithm, k))

    # what the study needs to tune it (docs/your-algorithm.md) -----------------
    #: hyperparameter -> the values its benchmark grid runs (their product), per scale name
    #: (``"*"``: any scale not named); empty: the algorithm's own defaults
    tuning: ClassVar[dict] = {}
    #: the hyperparameter whose grid the study extends past an edge (None: none)
    tuned: ClassVar[str | None] = None
    #: the study's population rule: ``"scale"`` (the scale's population on the task, GC-PFO's;
    #: None there: the task's default) or ``"evolution"`` (each of the scale's evolution populations)
    populations: ClassVar[str] = "scale"

    @classmethod
    def study_grid(cls, scale, task: str) -> list[tuple[dict, int | None]]:
        """``(hyperparameters, population)`` of each setting the study's benchmark runs on ``task``
        at ``scale`` (a :class:`codescape.study.Scale`): the product of ``tuning``'s values at
        each population of the ``populations`` rule."""
        values = cls.tuning.get(scale.name, cls.tuning.get("*", {}))
        pops = ([int(p) for p in scale.evo_populations[task]] if cls.populations == "evolution"
                else [scale.population.get(task)])
        keys = list(values)
        return [(dict(zip(keys, combo)), p) for combo in itertools.product(*(values[k] for k in keys)) for p in pops]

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

    def population_for(self, dim: int) -> int:
        """Candidates per iteration on a task that fixes none (a custom task's ``TaskInfo``
        without ``population``): CMA-ES's rule ``4 + floor(3 ln dim)`` (Hansen 2016), which the
        algorithms without a rule of their own share; a subclass with one overrides it."""
        return 4 + int(3 * math.log(max(int(dim), 1)))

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


def evaluation(task, algo: Algorithm, traced: bool = False, rows_per_run: int | None = None):
    """``X -> (losses, grads or None)``, sanitised (:func:`sanitize`): ``task``'s batched
    evaluation as ``algo`` needs it: without gradients, with them, or with them for its first
    ``grad_rows`` candidates only (the rest told a zero gradient). ``traced``: the form for use
    inside another jitted program; ``rows_per_run``: ``X`` holds several runs' candidates, each
    run's ``rows_per_run`` in turn (every row then takes a gradient, those past ``grad_rows``
    zeroed: the same numbers, at the full cost)."""
    vg = task.evaluator(True) if traced else task.batch_value_and_grad
    lo = task.evaluator(False) if traced else task.batch_loss
    k = algo.grad_rows
    if not algo.uses_grad:
        return lambda X: sanitize(lo(X), None)
    if k is None:
        return lambda X: sanitize(*vg(X))
    if rows_per_run is not None:
        def masked(X):
            L, G = vg(X)
            first = (jnp.arange(X.shape[0]) % rows_per_run) < k
            return sanitize(L, jnp.where(first[:, None], G, 0.0))

        return masked

    def split(X):
        L1, G1 = vg(X[:k])
        L2 = lo(X[k:])
        return sanitize(jnp.concatenate([L1, L2]), jnp.concatenate([G1, jnp.zeros_like(X[k:])]))

    return split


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


def start(algo: Algorithm, key, dim: int, morphology) -> Any:
    """``algo.init(key, dim)``, with ``morphology=`` (the task's boolean mask of morphology
    coordinates) for an ``init`` that takes it: the built-in GC-PFO ablations do, a plug-in
    written as ``init(self, key, dim)`` need not."""
    params = inspect.signature(algo.init).parameters
    if "morphology" in params or any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return algo.init(key, dim, morphology=morphology)
    return algo.init(key, dim)
