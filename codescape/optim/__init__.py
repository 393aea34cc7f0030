"""Optimisers behind one ``init`` / ``ask`` / ``tell`` interface, and the run loop."""

from . import evolution, gradient, pfo
from .base import Algorithm, hyperparameters, jitted, make, names, sanitize
from .evolution import CMAES, GA
from .gradient import SGD, Adam
from .loop import Result, default_population, optimize
from .pfo import GCPFO, PFO, GCPFONoP2, GCPFONoP3

__all__ = [
    "Algorithm", "make", "names", "hyperparameters", "jitted", "sanitize",
    "GCPFO", "PFO", "GCPFONoP2", "GCPFONoP3", "SGD", "Adam", "CMAES", "GA",
    "Result", "optimize", "default_population",
]
