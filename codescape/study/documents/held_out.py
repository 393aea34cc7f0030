"""The report's held-out section, from the summary: each algorithm at its selected setting on
seeds that no selection saw."""

from __future__ import annotations

from ..names import label
from ..scales import Scale
from .doc import Doc

__all__ = ["held_out"]


def _losses(losses: list) -> str:
    return ", ".join(f"{v:.4g}" for v in losses)


def held_out(doc: Doc, s: dict, sc: Scale, figs: dict):
    got = s.get("held_out")
    if not got:
        return
    seeds = ", ".join(map(str, s["held_out_seeds"]))
    doc.h(2, "Held-out seeds (codescape, not the paper's)")
    doc.p(f"Each algorithm at the setting the benchmark selected on seeds {', '.join(map(str, sc.seeds))}, run again on "
          f"seeds {seeds}, which no selection saw; every loss is the run's float64-confirmed best. The mean is the "
          "paper's reading; the median beside it is one that a single seed cannot move far. 'Unstable' counts the "
          "designs whose loss spreads beyond the stability tolerance under rounding-sized moves (or diverges); the "
          "time-step columns give the mean loss of the same designs at a smaller time step.")
    for t, algos in got.items():
        win = s["held_out_winners"][t]
        factors = sorted({f for row in algos.values() for f in row["timestep"]}, key=int)
        rows = []
        for a, row in sorted(algos.items(), key=lambda kv: kv[1]["mean"]):
            steps = [f"{sum(row['timestep'][f]) / len(row['timestep'][f]):.4g}" if row["timestep"].get(f) else "—"
                     for f in factors]
            rows.append([label(a) + (" (lowest mean)" if a == win["mean"] else ""), f"{row['mean']:.4g}",
                         f"{row['median']:.4g}" + (" (lowest)" if a == win["median"] else ""),
                         f"{row['selected_mean']:.4g}", ", ".join(map(str, row["seeds"])), _losses(row["losses"]),
                         f"{row['unstable']} of {row['measured']}", *steps])
        doc.h(3, t)
        doc.table(["algorithm", "held-out mean", "held-out median", "mean on the selection's seeds", "seeds",
                   "losses", "unstable", *(f"mean at dt / {f}" for f in factors)], rows)
