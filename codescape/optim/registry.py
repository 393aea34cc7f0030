"""The algorithm registry: names -> classes, those installed packages register through entry
points, and classes named by a path (``module.path:ClassName`` or ``path/to/file.py:ClassName``);
building one from its name and settings, checked in the order a user makes errors."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import os
import sys
from pathlib import Path

from ..config import coerce
from .base import ROLES, Algorithm

__all__ = ["register", "registered", "names", "hyperparameters", "resolve", "make", "default_population",
           "check_algorithm", "ENTRY_POINTS"]

#: the entry-point group through which an installed package registers algorithm names
ENTRY_POINTS = "codescape.algorithms"

_REGISTRY: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    _REGISTRY[cls.name] = cls
    return cls


def registered(name: str) -> type[Algorithm] | None:
    """The class registered as ``name`` in this process (no import, no entry point loaded), or None."""
    return _REGISTRY.get(name)


def _entry_points() -> dict:
    """name -> entry point, of the installed packages' group :data:`ENTRY_POINTS`."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINTS)}


def names(*roles: str, in_study: bool | None = None) -> list[str]:
    """Registered algorithm names in their order (:attr:`Algorithm.rank`), then those installed
    packages register (:data:`ENTRY_POINTS`, not loaded: role ``"plug-in"``); with ``roles``, only
    the algorithms of those roles (:data:`ROLES`), with ``in_study``, only those every study runs
    (or only those it does not)."""
    bad = [r for r in roles if r not in ROLES]
    if bad:
        raise ValueError(f"unknown role(s) {bad}; valid roles: {', '.join(ROLES)}")
    cls = sorted(_REGISTRY.values(), key=lambda c: (c.rank, c.name))
    out = [c.name for c in cls if (not roles or c.role in roles) and (in_study is None or c.in_study == in_study)]
    if (not roles or "plug-in" in roles) and not in_study:
        out += sorted(set(_entry_points()) - set(_REGISTRY))
    return out


def hyperparameters(name: str) -> list[str]:
    """The settable fields of algorithm ``name``."""
    return [f.name for f in dataclasses.fields(_get(name))]


def _checked(cls, where: str) -> type[Algorithm]:
    """``cls`` if it is an :class:`Algorithm` with its own ``init``, ``ask`` and ``tell``."""
    if not isinstance(cls, type):
        raise ValueError(f"{where} is a {type(cls).__name__}, not a class: name a subclass of codescape.optim.Algorithm")
    if not issubclass(cls, Algorithm):
        raise ValueError(f"{where}: {cls.__name__} is not a codescape.optim.Algorithm; subclass it (a frozen dataclass "
                         "with init / ask / tell, docs/your-algorithm.md)")
    missing = [m for m in ("init", "ask", "tell") if getattr(cls, m) is getattr(Algorithm, m)]
    if missing:
        raise ValueError(f"{where}: {cls.__name__} does not implement {', '.join(missing)} (the init / ask / tell "
                         "interface, codescape/optim/base.py)")
    if not dataclasses.is_dataclass(cls):
        raise ValueError(f"{where}: {cls.__name__} is not a dataclass; decorate it with @dataclass(frozen=True)")
    return cls


def _import(module: str):
    """The module ``module`` names: an importable one, one of the directory the command runs in,
    one of the clone codescape is installed from (its ``examples/``), or a file ``path/to/file.py``."""
    if module.endswith(".py"):
        path = Path(module).expanduser().resolve()
        if not path.is_file():
            raise FileNotFoundError(f"no file {path}")
        name = f"codescape_plugin_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:12]}"
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod  # dataclasses look their module up while the class is built
            try:
                spec.loader.exec_module(mod)
            except BaseException:
                del sys.modules[name]
                raise
        return sys.modules[name]
    top = module.split(".")[0]
    if importlib.util.find_spec(top) is None:
        clone = str(Path(__file__).resolve().parents[2])  # the clone's root, for an install from one
        for where in (os.getcwd(), clone):
            if (Path(where) / top).exists() or (Path(where) / f"{top}.py").exists():
                if where not in sys.path:
                    sys.path.append(where)
                break
    return importlib.import_module(module)


def _from_path(spec: str) -> type[Algorithm]:
    """The class ``module.path:ClassName`` (or ``path/to/file.py:ClassName``) names, imported on use."""
    module, _, attr = spec.rpartition(":") if spec.count(":") > 1 else spec.partition(":")
    if not module or not attr:
        raise ValueError(f"algorithm {spec!r}: a path is 'module.path:ClassName' or 'path/to/file.py:ClassName'")
    try:
        obj = _import(module)
    except Exception as e:  # an ImportError, a missing file, or the module's own error
        raise ValueError(f"algorithm {spec!r}: module {module!r} does not import ({type(e).__name__}: {e})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            have = sorted(n for n in dir(obj) if isinstance(getattr(obj, n), type) and not n.startswith("_"))
            raise ValueError(f"algorithm {spec!r}: module {module!r} has no {attr!r}; its classes: {', '.join(have) or 'none'}")
        obj = getattr(obj, part)
    return _checked(obj, f"algorithm {spec!r}")


def resolve(name: str) -> type[Algorithm]:
    """The class of algorithm ``name``: a registered name, one an installed package registers
    through the entry-point group :data:`ENTRY_POINTS`, or a path ``module.path:ClassName``."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if ":" in name:
        return _from_path(name)
    eps = _entry_points()
    if name in eps:
        try:
            obj = eps[name].load()
        except Exception as e:
            raise ValueError(f"algorithm {name!r} (entry point {eps[name].value!r} of group {ENTRY_POINTS}) does not "
                             f"load ({type(e).__name__}: {e})") from None
        return _checked(obj, f"algorithm {name!r} (entry point {eps[name].value!r})")
    raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(names())}, or a path "
                     "'module.path:ClassName'")


def _get(name: str) -> type[Algorithm]:
    return resolve(name)


def make(name: str, **hparams) -> Algorithm:
    """Build algorithm ``name`` (:func:`resolve`: a name or ``module.path:ClassName``) with
    hyperparameters (strings from the CLI are coerced)."""
    cls = _get(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(hparams) - set(fields))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for {name}; valid: {', '.join(fields)}")
    return cls(**{k: coerce(fields[k], v) for k, v in hparams.items()})


def default_population(task, algo: Algorithm | str | None = None) -> int:
    """Candidates per iteration: the task's ``info.population`` (the paper: 250 for
    Locomotion_84, 500 otherwise); on a task that fixes none (a custom task by default), the
    algorithm's own rule for the task's dimension (:meth:`Algorithm.population_for`: CMA-ES's
    ``4 + floor(3 ln n)`` for most, 5 regions of ``particles`` for GC-PFO)."""
    if task.info.population is not None:
        return int(task.info.population)
    algo = make(algo) if isinstance(algo, str) else (algo or Algorithm())
    return int(algo.population_for(task.dim))


def check_algorithm(algo, hparams: dict) -> type[Algorithm]:
    """The algorithm's class, checked before anything about the run: the name resolves (a
    registered name, an entry point or ``module.path:ClassName``), then every keyword is one
    of its hyperparameters with a valid value. The errors come in the order a user makes
    them: a wrong name is reported before a wrong setting, and both before a short budget."""
    if isinstance(algo, str):
        make(algo, **hparams)  # resolves, then checks every keyword and value
        return resolve(algo)
    if not isinstance(algo, Algorithm):
        raise TypeError(f"algorithm must be a name or an Algorithm instance, got {type(algo).__name__}")
    if hparams:
        raise ValueError("pass hyperparameters either in the Algorithm or as keywords, not both")
    return type(algo)
