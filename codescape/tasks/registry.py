"""The task registry: names, configurations, ``make`` and the time-step refinements.

A registered task is a factory and its frozen configuration dataclass
(:mod:`codescape.config` routes flat and dotted keys to it). ``make`` builds one
at a fidelity (:mod:`codescape.tasks.fidelity`): the configuration as written
(``"paper"``) or refined to the task's converged time step (``"converged"``).
"""

from __future__ import annotations

from typing import Callable

from .. import config as ccfg
from .base import Task
from .fidelity import CONVERGED, FIDELITIES

__all__ = ["register", "make", "from_record", "names", "config_keys", "config_class", "refined", "refinable",
           "overrides"]


_REGISTRY: dict[str, tuple[Callable[..., Task], type]] = {}


def register(name: str, factory: Callable[..., Task], config_cls: type):
    """Register ``factory(config) -> Task`` under ``name``; ``config_cls`` is a frozen dataclass."""
    _REGISTRY[name] = (factory, config_cls)


def names() -> list[str]:
    """Registered task names."""
    return sorted(_REGISTRY)


def config_class(name: str) -> type:
    """The configuration dataclass of task ``name``."""
    return _get(name)[1]


def config_keys(name: str) -> list[str]:
    """The flat configuration keys ``make(name, ...)`` accepts."""
    return ccfg.flat_keys(config_class(name))


def _get(name: str):
    key = str(name).lower()
    if key not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(names())}")
    return _REGISTRY[key]


def make(name: str, fidelity: str = "paper", **config) -> Task:
    """Build a registered task, overriding configuration keys (e.g. ``steps=200``).

    Keys are flat (``dt=0.002``) and routed to the configuration that owns them
    (the task's or its engine's, see :mod:`codescape.config`), or dotted
    (``physics.dt=0.002``). ``fidelity="converged"`` simulates the same span of
    time at the task's converged time step (:func:`overrides`);
    ``"paper"`` keeps the configuration's own.

    Raises:
      ValueError: for an unknown task, fidelity or configuration key (the
        message lists the valid ones).
    """
    factory, cls = _get(name)
    return factory(ccfg.build(cls, overrides(name, fidelity, **config), what=_what(name)))


def _what(name: str) -> str:
    return f"task {name!r} (besides fidelity: {', '.join(FIDELITIES)})"


def from_record(name: str, config: dict | None) -> Task:
    """Rebuild task ``name`` from the configuration a run recorded (``to_dict`` of its config)."""
    factory, cls = _get(name)
    return factory(ccfg.from_dict(cls, config))


def refinable() -> list[str]:
    """The registered tasks that :func:`refined` can refine (their configuration has ``refined``)."""
    return [n for n in names() if callable(getattr(config_class(n), "refined", None))]


def refined(name: str, factor: int, **config) -> dict:
    """The configuration overrides of task ``name`` (configured by ``config``) at a ``factor``
    times smaller time step over the same span of time, for ``make(name, **refined(...))``.

    A check of the discretisation, not a new task: a design whose loss moves much between
    ``factor`` 1, 2 and 4 exploits the time step. The configuration's ``refined(factor)``
    says what changes (locomotion: ``dt``, ``steps`` and the per-step ``damping``). A
    ``fidelity`` in ``config`` applies first: ``refined(name, 2, fidelity="converged")`` is
    twice as fine as the converged step.

    Raises:
      ValueError: for a task without a refinement (the message names those with one) or a
        factor that is not a whole number >= 1.
    """
    config = overrides(name, config.pop("fidelity", "paper"), **config)
    cls = config_class(name)
    if not callable(getattr(cls, "refined", None)):
        raise ValueError(f"task {name!r} has no time-step refinement; tasks with one: {', '.join(refinable())}")
    if isinstance(factor, bool) or int(factor) != factor or factor < 1:
        raise ValueError(f"the refinement factor must be a whole number >= 1, got {factor!r}")
    new = ccfg.build(cls, config, what=_what(name)).refined(int(factor))
    kept = {k: v for k, v in config.items() if k.rsplit(".", 1)[-1] not in new}
    return {**kept, **new}


def overrides(name: str, fidelity: str = "paper", **config) -> dict:
    """``config`` at ``fidelity``: as given for ``"paper"``, refined to the task's converged
    step (:data:`CONVERGED`) for ``"converged"``.

    Raises:
      ValueError: for another fidelity (the message names the valid ones) or a task without a
        measured converged step (it names those with one).
    """
    if fidelity not in FIDELITIES:
        raise ValueError(f"unknown fidelity {fidelity!r}; valid fidelities: {', '.join(FIDELITIES)}")
    if fidelity == "paper":
        return dict(config)
    key = str(name).lower()
    if key not in CONVERGED:
        raise ValueError(f"task {name!r} has no measured converged time step; tasks with one: {', '.join(CONVERGED)}")
    factor = CONVERGED[key].factor
    return dict(config) if factor == 1 else refined(key, factor, **config)
