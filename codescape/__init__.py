"""codescape: robot co-design research (Vaish & Brock, RA-L 2026, and beyond).

The layers, bottom up (``docs/architecture.md``): :mod:`codescape.physics`
(engines) -> :mod:`codescape.tasks` (design spaces, losses, registry) ->
:mod:`codescape.optim` (algorithms and the run loop) -> :mod:`codescape.runs`
(run directories) -> :mod:`codescape.analysis` (landscape structure) ->
:mod:`codescape.cli` (the ``codescape`` command).
"""

from . import analysis, io, optim, physics, runs, tasks
from .optim import optimize, optimize_many
from .tasks import confirm, stability

__version__ = "0.1.0"
__all__ = ["physics", "tasks", "optim", "runs", "analysis", "io", "optimize", "optimize_many", "confirm", "stability", "__version__"]
