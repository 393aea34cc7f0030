"""The report's convergence section, from the summary: each candidate time step judged on the
designs found searching at it, evaluated again four times finer, and the rule's verdict."""

from __future__ import annotations

from ..names import label
from ..scales import Scale
from .doc import Doc, pct

__all__ = ["convergence"]


def _step(k: str) -> str:
    return "dt" if k == "1" else f"dt / {k}"


def _verdict_row(k: str, row: dict) -> list:
    v = row.get("verdict")
    if v is None:
        return [_step(k), f"0 of {row['planned']}", "—", "—", "—", "—"]
    outliers = ", ".join(f"{label(row['designs'][i]['algo'])} seed {row['designs'][i]['seed']}" for i in v["outliers"])
    return [_step(k), f"{v['designs']} of {row['planned']}", pct(v["median"]), f"{v['within']} of {v['designs']}",
            outliers or "—", "yes" if v["holds"] else "no"]


def _algorithms(got: dict) -> list[list]:
    """Per algorithm and candidate step: its designs' mean loss there and four times finer."""
    rows = []
    for k, row in got["factors"].items():
        algos = dict.fromkeys(d["algo"] for d in row["designs"])
        for a in algos:
            ds = [d for d in row["designs"] if d["algo"] == a]
            rows.append([_step(k), label(a), len(ds), f"{sum(d['found'] for d in ds) / len(ds):.4g}",
                         f"{sum(d['finer'] for d in ds) / len(ds):.4g}", sum(d["chaotic"] for d in ds)])
    return rows


def convergence(doc: Doc, s: dict, sc: Scale, figs: dict):
    got = s.get("convergence")
    if not got:
        return
    finer = s["convergence_finer"]
    doc.h(2, "A converged time step (codescape, not the paper's)")
    doc.p(f"Each candidate step dt / k is judged on the best designs of every algorithm at its selected setting, "
          f"searching at dt / k (a design found at a step can exploit that step), each evaluated again {finer} times "
          f"finer. A design's change is |L_finer - L| / |L|. The rule, fixed before any measurement "
          "(codescape/study/convergence.py): a step holds when the median change is at most 2% and no design changes "
          "by more than 10% unless its stability spread marks it chaotic; the converged step is the largest that "
          "holds, else the one at which the most designs stay within 2%.")
    for t, g in got.items():
        doc.h(3, t)
        doc.table(["step searched at", "designs measured", "median change", "within 2%",
                   "beyond 10% and not chaotic", "holds"], [_verdict_row(k, r) for k, r in g["factors"].items()])
        c = g["converged"]
        if c is None:
            doc.p("Not every planned design has been measured yet: no verdict.")
        elif c["holds"]:
            doc.p(f"Converged step: {_step(str(c['factor']))}, the largest candidate that holds.")
        else:
            doc.p(f"No candidate step holds (a finding, not a failure): the most designs stay within 2% at "
                  f"{_step(str(c['factor']))}.")
        doc.table(["step searched at", "algorithm", "designs", "mean loss there", f"mean loss {finer} times finer",
                   "chaotic"], _algorithms(g))
