"""Optimisers behind one ``init`` / ``ask`` / ``tell`` interface, and the run loop."""

from . import ablations, evolution, gradient, peers, pfo, variants  # noqa: F401 (registers the algorithms)
from .base import Algorithm, jitted, sanitize
from .registry import hyperparameters, make, names, register, resolve
from .evolution import CMAES, GA
from .gradient import SGD, Adam
from .registry import check_algorithm
from .loop import default_population, optimize
from .many import optimize_many
from .result import Result
from .ablations import GCPFONoP2, GCPFONoP3
from .pfo import GCPFO, PFO
from .variants import GCPFOPlus, GCPFOPlusPlus
from .peers import ASEBO, GuidedES, SepCMAES

__all__ = [
    "Algorithm", "make", "names", "register", "resolve", "hyperparameters", "jitted", "sanitize",
    "GCPFO", "PFO", "GCPFONoP2", "GCPFONoP3", "GCPFOPlus", "GCPFOPlusPlus", "SGD", "Adam", "CMAES", "GA", "GuidedES", "SepCMAES", "ASEBO",
    "Result", "optimize", "optimize_many", "check_algorithm", "default_population",
]
