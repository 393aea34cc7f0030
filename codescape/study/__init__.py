"""The paper's study: benchmark grid, sample efficiency, exploration, ablation,
landscape structure, the open choices, best designs, and one report.

One direction of flow (``docs/architecture.md``):

* run side: :mod:`.scales`, :mod:`.plan` (with :mod:`.tuning`), :mod:`.cells`,
  :mod:`.packing`, :mod:`.store`, :mod:`.runner` (:func:`run_study`) and the executors;
* :mod:`.results`: a study directory read once (:func:`load_results`);
* :mod:`.summary`: every reported number from the results (:func:`summarise`;
  definitions in :mod:`.definitions`);
* :mod:`.documents`: ``report.md``, ``report.html`` and the figures from the summary
  (:func:`write_report`).

``codescape reproduce --scale smoke|laptop|paper --out DIR`` runs all of it;
:func:`reproduce` is the same from Python.
"""

from . import packing  # noqa: F401  (registers the ``pack`` kind of cell)
from . import jobs  # noqa: F401 (registers the built-in kinds of cell)
from .cells import Cell, execute
from .documents import write_report
from .pipeline import reproduce
from .results import Results
from .results import load as load_results
from .runner import InProcess, run_study
from .scales import PARTS, SCALES, TASKS, Scale, scale
from .summary import committed, summarise
from .tuning import Selection

__all__ = ["reproduce", "run_study", "load_results", "Results", "summarise", "committed", "write_report", "Scale", "SCALES",
           "PARTS", "TASKS", "scale", "Cell", "execute", "InProcess", "Selection"]
