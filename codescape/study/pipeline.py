"""The study from end to end, in one direction: run the cells (:mod:`.runner`), read the results
(:mod:`.results`), compute the summary (:mod:`.summary`), render the documents
(:mod:`.documents`), and with a results store, write it there and commit it."""

from __future__ import annotations

from pathlib import Path

from . import store
from .documents import write_report
from .results import load
from .runner import run_study
from .scales import scale as get_scale

__all__ = ["reproduce"]


def reproduce(scale="smoke", out="study", only=None, executor=None, progress: bool = True, report: bool = True,
              pack: int = 0, results=None, commit: bool = False, stop_after: int | None = None, algorithms=()) -> dict:
    """Run the study at ``scale`` into ``out`` (:func:`~.runner.run_study`, whose arguments these
    are), then write its report (``report``); with a results store ``results``, write the
    store's ``study.json``, ``failed.json`` and the report there, committed with ``commit``.

    Returns:
      ``{"dir", "cells", "failed", "report"}`` (``report``: the path of ``report.html`` or None).
    """
    r = run_study(scale, out, only=only, executor=executor, progress=progress, stop_after=stop_after, pack=pack,
                  results=results, commit=commit, algorithms=algorithms)
    path = write_report(load(out)) if report else None
    if results is not None:
        name = get_scale(scale).name
        store.export_report(Path(out), Path(results), report=path is not None)
        if commit:
            store.commit(Path(results), f"Study {name}: the report" if path is not None else f"Study {name}: study.json")
    return {**r, "report": path}
