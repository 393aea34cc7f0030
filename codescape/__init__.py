"""codescape: robot co-design research (Vaish & Brock, RA-L 2026, and beyond)."""

from . import analysis, io, optim, tasks
from .optim import optimize

__version__ = "0.1.0"
__all__ = ["tasks", "optim", "analysis", "io", "optimize", "__version__"]
