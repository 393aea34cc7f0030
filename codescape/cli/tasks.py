"""``codescape tasks``: the registered tasks, their dimensions and defaults."""

from __future__ import annotations


def add_parser(p):
    p.set_defaults(fn=run)


def run(args) -> int:
    from .. import tasks

    for name in tasks.names():
        t = tasks.make(name)
        conv = tasks.CONVERGED.get(name)
        step = "" if conv is None else "  converged step dt" + (f" / {conv.factor}" if conv.factor > 1 else "")
        print(f"{name:18s} dim {t.dim:4d}  morphology {t.space.n_morphology:4d}  control {t.space.n_control:3d}  "
              f"population {t.info.population}{step}  {t.info.description}")
    return 0
