"""The paper's study: benchmark grid, sample efficiency, exploration, ablation,
landscape structure, the open choices, best designs, and one report.

``codescape reproduce --scale smoke|laptop|paper --out DIR`` runs it;
:func:`run_study` is the same from Python. See :mod:`.scales` for what each
scale runs, :mod:`.plan` for the cells, :mod:`.summarise` for the definitions
of every reported number and :mod:`.report` for the page.
"""

from .cells import Cell, execute
from .plan import Selection
from .runner import InProcess, run_study
from .scales import PARTS, SCALES, TASKS, Scale, scale

__all__ = ["run_study", "Scale", "SCALES", "PARTS", "TASKS", "scale", "Cell", "execute", "InProcess", "Selection"]
