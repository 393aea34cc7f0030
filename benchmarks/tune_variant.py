"""Choose codescape's GC-PFO variant on tuning seeds, then report it on held-out seeds.

Every run is one ``codescape.optimize`` at the laptop scale's task settings, budgets and
populations (``codescape.study.scales.LAPTOP``; ``--budget`` overrides B), and every
loss is its best design's float64 loss (``task.confirm``). Runs are appended to a JSON
lines file as they finish (one line per run, the file rewritten atomically), so a
killed or interrupted sweep resumes where it stopped, and several sweeps (say one per task)
can share one file; commit the file to share it. Each run also checkpoints in its own directory
(``--runs``, default ``runs/tune_variant``), so a run stopped mid-way resumes on the same machine.

``--phase tune`` runs the candidates (``CANDIDATES``, or ``--only NAME ...``) on the
tuning seeds 0-4. ``--phase held-out`` runs the frozen preset (``--preset``), literal GC-PFO and every
baseline at the hyperparameters the laptop benchmark tuned (``--tuned``: its selections
pinned in ``docs/results/variant/laptop-reference.json``; PFO under both loss scalings) and every
baseline at a later study's selection (``at_study``): the paper-locomotion study's on the locomotion
tasks (``NAME@paper-locomotion``, the peers among them once that study holds them), the current
laptop study's on manipulation (``NAME@laptop``, the peers among them), on
seeds 100-104, which no choice ever saw; it refuses tuning seeds. Both print per task the mean (std) confirmed loss of each
configuration and its margin over the best of the others it is compared with:
``(imp - imp_best) / |imp_best|``, ``imp = (L_init - L) / |L_init|`` as the study's.

    python benchmarks/tune_variant.py --phase tune --tasks locomotion_84
    python benchmarks/tune_variant.py --phase tune --only pfo-std drift-0.3 --seeds 0 1
    python benchmarks/tune_variant.py --phase held-out --budget 25000 --tasks locomotion_84 locomotion_155
    python benchmarks/tune_variant.py --phase tune --table   # print what is there, run nothing

Round two (issue 39: the options of ``codescape/optim/guidance.py``): ``--phase tune2`` runs the
candidates ``ROUND2`` *and* every reference configuration on the tuning seeds at the budgets the
variant is reported at (``ROUND2_BUDGET``: 25,000 on the locomotion tasks, the laptop sizes on
manipulation), into ``docs/results/variant/tune2.jsonl``. The references are every tuned
baseline (on the locomotion tasks at the paper-locomotion study's selections, which are the best
at these budgets; on manipulation at the laptop study's), PFO under both loss scalings, literal
GC-PFO and ``gc-pfo+``. The rule, fixed before the first run: the candidate with the largest mean,
over the four tasks, of its margin over the best reference run on the same seeds and budget; the
two best are then run at 50,000 on the locomotion tasks (``--budget 50000 --only A B`` with their
references), and the frozen preset is the one of the two whose mean margin, with the locomotion
margins at 50,000, is larger. ``--table`` prints the selection.

    python benchmarks/tune_variant.py --phase tune2 --tasks locomotion_84 locomotion_155
    python benchmarks/tune_variant.py --phase tune2 --tasks manipulation_216 manipulation_320
    python benchmarks/tune_variant.py --phase tune2 --table

``--phase horizon`` (issue 39) runs Manipulation_216 at the paper's horizon and environments
(``HORIZON``: 2,400 steps, 20 environments, B = 2,500, population 100, held-out seeds 100-102),
where no other run has been made: the preset, literal GC-PFO, Adam at the laptop benchmark's rate
and one grid step either side, CMA-ES at its laptop setting, into
``docs/results/variant/horizon.jsonl``, with the L_init of the designs every algorithm starts from.

    python benchmarks/tune_variant.py --phase horizon --preset gc-pfo++
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import codescape as cs
from codescape import io as cio
from codescape import tasks
from codescape.runs import RunDir
from codescape.study.plan import VARIANTS
from codescape.study.scales import LAPTOP, TASKS
from codescape.study.summary.landscape import WHY
from codescape.study.definitions import improvement, margin
from codescape.study.cells import init_designs
from codescape.study.variant import AT_PAPER, PRESETS, held_out, horizon, is_baseline
from codescape.tasks.locomotion import ROBOT_INFO

TUNING_SEEDS = (0, 1, 2, 3, 4)
HELD_OUT_SEEDS = (100, 101, 102, 103, 104)
GC = dict(particles=LAPTOP.particles, sigma=LAPTOP.sigma)
STD = dict(loss_scaling="standardize")

#: the variants tried on the tuning seeds: (algorithm, options); every GC-PFO option is in optim/pfo.py
CANDIDATES = {
    "gc-pfo": ("gc-pfo", {}),
    "pfo-std": ("pfo", STD),
    "gc-std": ("gc-pfo", STD),
    "sqrt-std": ("gc-pfo", {**STD, "step": "sqrt"}),
    "blend-0.8": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8}),
    "blend-0.8-clip": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8, "grad_norm": "clip"}),
    # PFO's isotropic step (shrinkage 1: C unused) plus a move along the gradient, as long as
    # the region's gradients agree; dead regions reseeded
    **{f"drift-{g}": ("gc-pfo", {**STD, "shrinkage": 1.0, "grad_step": g, "dead": "reseed"}) for g in (0.1, 0.3, 1.0)},
    **{f"blend-drift-{g}": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8, "grad_step": g, "dead": "reseed"})
       for g in (0.3,)},
    # the paper's step geometry, standardised losses, plus the drift
    "gc-std-drift-0.3": ("gc-pfo", {**STD, "grad_step": 0.3, "dead": "reseed"}),
    # added after the first round: a longer drift helped on Locomotion_155 and Manipulation_216
    **{f"drift-{g}": ("gc-pfo", {**STD, "shrinkage": 1.0, "grad_step": g, "dead": "reseed"}) for g in (3.0, 10.0)},
    "gc-std-drift-1.0": ("gc-pfo", {**STD, "grad_step": 1.0, "dead": "reseed"}),
}


#: round two's candidates (issue 39), over gc-pfo+'s options: gradient trust that follows the chaos,
#: a covariance learned from selection (alone, with the drift, mixed with C), momentum per particle
PLUS = {**STD, "shrinkage": 1.0, "grad_step": 3.0, "dead": "reseed"}
ROUND2 = {
    "plus-trust": ("gc-pfo", {**PLUS, "chaos_trust": 1.0}),
    "plus-selcov": ("gc-pfo", {**PLUS, "selection_cov": 0.2}),
    "plus-selcov-trust": ("gc-pfo", {**PLUS, "selection_cov": 0.2, "chaos_trust": 1.0}),
    "plus-momentum-trust": ("gc-pfo", {**PLUS, "momentum": 0.02, "chaos_trust": 1.0}),
    "selcov-mix-trust": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8, "selection_cov": 0.2, "chaos_trust": 1.0,
                                    "dead": "reseed"}),
    "pfo-selcov": ("pfo", {**STD, "selection_cov": 0.2}),
    "all": ("gc-pfo", {**PLUS, "selection_cov": 0.2, "chaos_trust": 1.0, "momentum": 0.02}),
}
ROUND2_BUDGET = {"locomotion_84": 25_000, "locomotion_155": 25_000, "manipulation_216": LAPTOP.budget["manipulation_216"],
                 "manipulation_320": LAPTOP.budget["manipulation_320"]}
#: where each task's reference settings come from in round two
ROUND2_TUNED = {"locomotion_84": "docs/results/paper-locomotion/summary.json",
                "locomotion_155": "docs/results/paper-locomotion/summary.json"}


def references(task: str, laptop: dict) -> dict:
    """Round two's references on ``task``: every tuned baseline at the study's selection (the
    paper-locomotion study's on the locomotion tasks), PFO under both scalings, GC-PFO, gc-pfo+."""
    tuned = json.loads(Path(ROUND2_TUNED[task]).read_text()) if task in ROUND2_TUNED else laptop
    out = baselines(tuned, task)
    out.setdefault("gc-pfo", ("gc-pfo", {}))
    out.setdefault("gc-pfo+", ("gc-pfo+", {}))
    return out


def selection2(records: list[dict], laptop: dict, seeds=TUNING_SEEDS) -> str | None:
    """Round two's frozen rule (module docstring): each candidate's mean, over the four tasks, of its
    margin over the best reference on the same seeds and budget (the locomotion margins at 50,000
    where both finalists have them)."""
    refs = {t: set(references(t, laptop)) for t in TASKS}
    by: dict = {}
    for r in records:
        by.setdefault((r["task"], r["budget"], r["name"]), {})[r["seed"]] = r["loss"]

    def imp(t, B, name):
        got = by.get((t, B, name), {})
        return float(np.mean(improvement(l_init(laptop, t), [got[s] for s in seeds]))) if set(seeds) <= set(got) else None

    rows = []
    for name in ROUND2:
        m = {}
        for t in TASKS:
            B = 50_000 if t.startswith("locomotion") and imp(t, 50_000, name) is not None else ROUND2_BUDGET[t]
            ref = [v for n in refs[t] if (v := imp(t, B, n)) is not None]
            mine = imp(t, B, name)
            if mine is None or not ref:
                break
            m[t] = margin(mine, max(ref))
        else:
            rows.append((float(np.mean(list(m.values()))), name, m))
    print("\nround two's selection (mean margin over the best reference, same seeds and budget):" if rows else
          "\nround two's selection: no candidate is complete on every task and tuning seed yet")
    for mean, name, m in sorted(rows, reverse=True):
        print(f"  {name:20s} mean {mean:+7.1%}  " + "  ".join(f"{t} {v:+7.1%}" for t, v in m.items()))
    return max(rows)[1] if rows else None


def baselines(tuned: dict, task: str) -> dict:
    """The laptop benchmark's tuned settings of every baseline on ``task``, PFO under both scalings."""
    sel = tuned["benchmark"][task]["selection"]
    out = {}
    for algo, s in sel.items():
        out[algo] = (algo, {**s["hparams"], "population": s["population"]})
    out["pfo-std"] = ("pfo", {**sel["pfo"]["hparams"], **STD, "population": sel["pfo"]["population"]})
    return out


#: the later studies whose selections the held-out runs also take (``at_study``): the paper-locomotion
#: study's on the locomotion tasks, the current laptop study's (which has the peers) on manipulation
AT_STUDY = {"locomotion_84": ("docs/results/paper-locomotion/summary.json", AT_PAPER),
            "locomotion_155": ("docs/results/paper-locomotion/summary.json", AT_PAPER),
            "manipulation_216": ("docs/results/laptop/summary.json", "@laptop"),
            "manipulation_320": ("docs/results/laptop/summary.json", "@laptop")}


def at_study(task: str, laptop: dict) -> dict:
    """Every tuned baseline at a later study's selection (``AT_STUDY``: the peers among them once that
    study has them), named ``algo@paper-locomotion`` or ``algo@laptop``; those that are the pinned
    laptop selection's run again (same algorithm, options and population) are left out."""
    if task not in AT_STUDY:
        return {}
    path, at = AT_STUDY[task]
    pop = lambda o: o.get("population") or ROBOT_INFO[task].population  # noqa: E731  (None: the task's default)
    mine = {n: (a, {**o, "population": pop(o)}) for n, (a, o) in baselines(laptop, task).items()}
    out = {}
    for n, (a, o) in baselines(json.loads(Path(path).read_text()), task).items():
        if is_baseline(n) and mine.get(n) != (a, {**o, "population": pop(o)}):
            out[n + at] = (a, o)
    return out


#: Manipulation_216 at the paper's horizon and environments (the task's defaults: 2,400 steps, 20
#: environments), where no other run has been made: held-out seeds, B = 2,500, population 100
HORIZON = {"task": "manipulation_216", "settings": {}, "budget": 2_500, "population": 100, "seeds": (100, 101, 102),
           "init_designs": 32}


def horizon_configs(laptop: dict, preset: str) -> dict:
    """The horizon check's configurations: the preset, literal GC-PFO, Adam at the laptop benchmark's
    rate and one grid step (x10) either side, CMA-ES at its laptop setting; all at ``HORIZON``'s population."""
    sel = laptop["benchmark"][HORIZON["task"]]["selection"]
    lr = float(sel["adam"]["hparams"]["learning_rate"])
    pop = {"population": HORIZON["population"]}
    return {preset: (preset, pop), "gc-pfo": ("gc-pfo", pop),
            **{("adam" if f == 1 else f"adam-lr{lr * f:g}"): ("adam", {"learning_rate": lr * f, **pop}) for f in (1, 0.1, 10)},
            "cma-es": ("cma-es", {**sel["cma-es"]["hparams"], **pop})}


def horizon_init(out: Path) -> float:
    """L_init at the paper's horizon: the mean float64 loss of the designs every algorithm starts
    from (as the study's ``init`` cell), computed once and kept as the file's ``L_init`` line."""
    for r in read(out):
        if r["name"] == "L_init":
            return float(r["loss"])
    task = _task(HORIZON["task"], HORIZON["settings"])
    L = np.asarray(task.confirm(init_designs(0, HORIZON["init_designs"], task.dim)), float)
    rec = {"name": "L_init", "task": HORIZON["task"], "seed": 0, "budget": 0, "settings": HORIZON["settings"],
           "loss": float(L[np.isfinite(L)].mean()), "losses": L.tolist()}
    append(out, rec)
    return rec["loss"]


def horizon_table(records: list[dict]):
    """The check as the report reads it (``study.variant.horizon``): each configuration per seed, then
    each preset's and literal GC-PFO's margin over the best baseline on the seeds all have run."""
    h = horizon(records)
    if h is None:
        return
    print(f"\n{h['task']} at the paper's horizon (L_init {h['L_init']:.4f}; B {h['budget']}, population "
          f"{h['population']}; {h['runs']} runs): float64 confirmed best loss (share of the design on the bounds)")
    for r in h["rows"]:
        cells = {s: f"{L:+.4f} ({b:.0%})" for s, L, b in zip(r["seeds"], r["loss"], r["on_bounds"])}
        print(f"  {r['name']:16s} " + "  ".join(f"{cells.get(s, ''):>15s}" for s in h["seeds"]) + f"  mean {r['mean']:+.4f}")
    for n, c in h["compared"].items():
        print(f"  {n}: {c['loss']:+.4f} vs {c['best']} {c['best_loss']:+.4f}: margin {c['margin']:+7.1%}  seeds {c['seeds']}")


def held_out_configs(task: str, laptop: dict, preset: str) -> dict:
    """The held-out runs on ``task``: the preset, literal GC-PFO, every baseline at the laptop
    benchmark's selection and at a later study's (``at_study``)."""
    return {preset: (preset, {}), "gc-pfo": ("gc-pfo", {}), **baselines(laptop, task), **at_study(task, laptop)}


_TASKS: dict = {}
#: each run's best design is also confirmed at this many times smaller a time step (``loss_dt4``)
DT_FACTOR = 4


def _task(task_name: str, settings: dict | None = None):
    """One task object per name and settings (default: the laptop scale's): its compiled programs
    are reused by every run."""
    settings = LAPTOP.tasks[task_name] if settings is None else settings
    key = (task_name, json.dumps(settings, sort_keys=True))
    if key not in _TASKS:
        _TASKS[key] = tasks.make(task_name, **settings)
    return _TASKS[key]


def run_one(task_name: str, algo: str, opts: dict, seed: int, budget: int, settings: dict | None = None,
            run_dir: Path | None = None) -> dict:
    """One run's record. With ``run_dir`` the run checkpoints there (``codescape.optimize``'s ``out``)
    and a run stopped mid-way resumes from it, to the same result; ``resumed`` then says that its
    ``seconds`` are this process's only."""
    task = _task(task_name, settings)
    opts = dict(opts)
    pop = opts.pop("population", LAPTOP.population[task_name])
    if algo in ("gc-pfo", "pfo", *VARIANTS, *PRESETS):  # the GC-PFO family at the laptop benchmark's settings
        opts = {**GC, **opts}
    resumed = run_dir is not None and RunDir(run_dir).has_checkpoint()
    t0 = time.time()
    res = cs.optimize(task, algo, budget=budget, seed=seed, population=pop, out=run_dir, resume=run_dir is not None,
                      **opts)
    x = np.asarray(res.best_x, float)
    loss = float(task.confirm(x[None])[0])
    seconds = round(time.time() - t0, 1)
    cols = {c: res.column(c).astype(float) for c in WHY if res.history and c in res.history[0]}
    diag = {c: float(np.mean(v[np.isfinite(v)])) for c, v in cols.items() if np.isfinite(v).any()}
    out = {"task": task_name, "algo": algo, "options": opts, "population": pop, "seed": seed, "budget": budget,
           "loss": loss, "found": float(res.best_loss), "seconds": seconds,
           "frozen_region_iterations": list(res.frozen_region_iterations), "diagnostics": diag, "best_x": x.tolist(),
           **({"resumed": True} if resumed else {})}
    if task_name in tasks.refinable():  # does the design exploit the time step? its float64 loss at dt / 4
        fine = _task(task_name, tasks.refined(task_name, DT_FACTOR, **(LAPTOP.tasks[task_name] if settings is None
                                                                       else settings)))
        out["loss_dt4"] = float(fine.confirm(x[None])[0])
    return out


def l_init(tuned: dict, task: str) -> float:
    return float(tuned["benchmark"][task]["L_init"])


def table(records: list[dict], tuned: dict, phase: str):
    for task in TASKS:
        rows = [r for r in records if r["task"] == task]
        if not rows:
            continue
        L0 = l_init(tuned, task)
        by = {}
        for r in rows:
            by.setdefault((r["name"], r["budget"]), []).append(r)
        print(f"\n{task}  (L_init {L0:.4f}; {phase} seeds; float64 confirmed best losses)")
        sel = tuned["benchmark"][task]["selection"]
        ref, ref_imp = reference(tuned, task)
        print(f"  the laptop benchmark's best tuned baseline: {ref} {sel[ref]['hparams']}, {sel[ref]['mean']:+.4f} "
              f"(imp {ref_imp:+.3f}, seeds {sel[ref]['seeds']}, laptop B)")
        budgets = sorted({b for _, b in by})
        for B in budgets:
            names = [n for n, b in by if b == B]
            imp = {n: float(np.mean(improvement(L0, [r["loss"] for r in by[(n, B)]]))) for n in names}
            for n in sorted(names, key=lambda n: -imp[n]):
                others = [imp[m] for m in names if m != n]
                best = max(others) if others else float("nan")
                L = np.array([r["loss"] for r in by[(n, B)]])
                seeds = sorted(r["seed"] for r in by[(n, B)])
                m = margin(imp[n], best) if others else float("nan")
                print(f"  B={B:6d} {n:16s} {L.mean():+.4f} ({L.std():.3f})  imp {imp[n]:+.3f}  "
                      f"margin over the best other {m:+7.1%}, over {ref} {margin(imp[n], ref_imp):+7.1%}"
                      f"  seeds {seeds}")


def verdict(records: list[dict], tuned: dict, preset: str):
    """The held-out table: the preset against the best baseline on the seeds all have run."""
    rows = held_out(records, {t: l_init(tuned, t) for t in TASKS}, preset)
    print(f"\nheld-out: {preset} against the best tuned baseline (PFO under both loss scalings among them), "
          "on the seeds every configuration has run")
    for r in rows:
        lit = "" if r["over_literal"] is None else f", over literal GC-PFO {r['over_literal']:+7.1%}"
        miss = f"  (not run yet: {', '.join(r['missing'])})" if r["missing"] else ""
        print(f"  {r['task']:17s} B={r['budget']:6d} {r['loss']:+.4f} vs {r['best']} {r['best_loss']:+.4f}: margin "
              f"{r['margin']:+7.1%}{lit}  seeds {r['seeds']}{miss}")
        fine = {n: [q["loss_dt4"] for q in records if q["task"] == r["task"] and q["budget"] == r["budget"]
                    and q["name"] == n and q["seed"] in r["seeds"] and "loss_dt4" in q] for n in (preset, r["best"])}
        if all(len(v) == len(r["seeds"]) for v in fine.values()):
            print(f"  {'':17s} {'':8s} at dt / {DT_FACTOR}: {np.mean(fine[preset]):+.4f} vs {np.mean(fine[r['best']]):+.4f}")
        if (e := r.get("every")) is not None:
            print(f"  {'':17s} {'':8s} against every tuned baseline ({len(e['baselines'])}): {e['loss']:+.4f} vs {e['best']} "
                  f"{e['best_loss']:+.4f}: margin {e['margin']:+7.1%}  seeds {e['seeds']}")


def why(records: list[dict], preset: str):
    """Literal GC-PFO beside the preset: the runs' diagnostics, mean over iterations and seeds."""
    rows = [r for r in records if r["name"] in ("gc-pfo", preset) and r.get("diagnostics")]
    if not rows:
        return
    print(f"\nwhy the literal algorithm loses here: run diagnostics, mean over iterations and seeds")
    print(f"  {'task':17s} {'B':>6s} {'algorithm':10s} " + " ".join(f"{h[:18]:>18s}" for h in WHY.values()))
    by = {}
    for r in rows:
        by.setdefault((r["task"], r["budget"], r["name"]), []).append(r["diagnostics"])
    for (t, B, n), ds in sorted(by.items()):
        print(f"  {t:17s} {B:6d} {n:10s} " + " ".join(f"{np.mean([d[c] for d in ds if c in d]):18.3g}" for c in WHY))


def reference(tuned: dict, task: str) -> tuple[str, float]:
    """The laptop benchmark's best tuned baseline on ``task`` (SGD, Adam, CMA-ES, GA) and its improvement."""
    L0 = l_init(tuned, task)
    sel = {k: v for k, v in tuned["benchmark"][task]["selection"].items() if k not in ("gc-pfo", "pfo")}
    ref = max(sel, key=lambda k: improvement(L0, sel[k]["mean"]))
    return ref, float(improvement(L0, sel[ref]["mean"]))


def selection(records: list[dict], tuned: dict, seeds=TUNING_SEEDS):
    """The frozen rule: among the candidates run on every tuning seed of every task at the laptop
    budgets, the one with the largest mean margin over the four tasks' best tuned baselines."""
    full = {}
    for r in records:
        if r["budget"] == LAPTOP.budget[r["task"]]:
            full.setdefault(r["name"], {}).setdefault(r["task"], {})[r["seed"]] = r["loss"]
    rows = []
    for name, by in full.items():
        if set(by) != set(TASKS) or any(set(seeds) - set(v) for v in by.values()):
            continue
        m = {}
        for t in TASKS:
            ref, ref_imp = reference(tuned, t)
            L0 = l_init(tuned, t)
            m[t] = margin(float(np.mean(improvement(L0, [by[t][s] for s in seeds]))), ref_imp)
        rows.append((float(np.mean(list(m.values()))), name, m))
    print("\nselection (candidates complete on every task and tuning seed; margin over each task's best tuned "
          "baseline):" if rows else "\nselection: no candidate is complete on every task and tuning seed yet")
    for mean, name, m in sorted(rows, reverse=True):
        print(f"  {name:16s} mean {mean:+7.1%}  " + "  ".join(f"{t} {v:+7.1%}" for t, v in m.items()))
    return max(rows)[1] if rows else None


def read(out: Path) -> list[dict]:
    return [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []


def append(out: Path, rec: dict) -> list[dict]:
    """Add one run to the file (rewritten atomically, under a lock, so that several sweeps
    can share it: each rereads what the others wrote); returns every run in it."""
    import fcntl

    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_name(out.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        records = read(out)
        key = lambda r: (r["task"], r["name"], r["seed"], r["budget"])  # noqa: E731
        if key(rec) not in {key(r) for r in records}:
            records.append(rec)
            cio.atomic_write(out, "".join(json.dumps(r) + "\n" for r in records).encode())
    return records


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--phase", choices=("tune", "held-out", "tune2", "horizon"), required=True)
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    ap.add_argument("--only", nargs="+", help="configurations by name (default: all of the phase)")
    ap.add_argument("--seeds", nargs="+", type=int)
    ap.add_argument("--budget", type=int, help="B (default: the laptop scale's per task)")
    ap.add_argument("--preset", default="gc-pfo+", help="the frozen variant (held-out phase)")
    ap.add_argument("--tuned", default="docs/results/variant/laptop-reference.json",
                    help="the laptop study's L_init and selections the variant's runs are made against (pinned at "
                         "ad77616; a later laptop study does not move them)")
    ap.add_argument("--out", default=None, help="JSON lines file (default docs/results/variant/<phase>.jsonl)")
    ap.add_argument("--runs", default="runs/tune_variant",
                    help="where each run checkpoints (DIR/<phase>/<task>/<name>/s<seed>-B<budget>), so that a run "
                         "stopped mid-way resumes there; 'none' for no checkpoints")
    ap.add_argument("--table", action="store_true", help="print the table of what is there; run nothing")
    a = ap.parse_args()
    tuned = json.loads(Path(a.tuned).read_text())
    seeds = tuple(a.seeds or (HELD_OUT_SEEDS if a.phase == "held-out" else TUNING_SEEDS))
    if a.phase == "tune2" and set(seeds) & set(HELD_OUT_SEEDS):
        raise SystemExit(f"tuning seeds must not include the held-out seeds {HELD_OUT_SEEDS}; got {seeds}")
    if a.phase == "horizon":
        seeds = tuple(a.seeds or HORIZON["seeds"])
    if a.phase in ("held-out", "horizon") and set(seeds) & set(TUNING_SEEDS):
        raise SystemExit(f"held-out seeds must not include the tuning seeds {TUNING_SEEDS}; got {seeds}")
    out = Path(a.out or f"docs/results/variant/{a.phase}.jsonl")

    def run_dir(task: str, name: str, seed: int, B: int) -> Path | None:
        return None if a.runs == "none" else Path(a.runs) / a.phase / task / name / f"s{seed}-B{B}"

    records = read(out)
    done = {(r["task"], r["name"], r["seed"], r["budget"]) for r in records}
    print(f"# {platform.processor() or platform.machine()}, codescape {cs.__version__}; {len(records)} runs in {out}")
    if a.phase == "horizon":
        if not a.table:
            horizon_init(out)
            configs = horizon_configs(tuned, a.preset)
            bad = sorted(set(a.only or ()) - set(configs))
            if bad:
                raise SystemExit(f"unknown configuration {bad}; choose from {', '.join(configs)}")
            B = a.budget or HORIZON["budget"]
            for seed in seeds:
                for name in a.only or list(configs):
                    algo, opts = configs[name]
                    if (HORIZON["task"], name, seed, B) in done:
                        continue
                    rec = {"name": name, **run_one(HORIZON["task"], algo, opts, seed, B, HORIZON["settings"],
                                                    run_dir(HORIZON["task"], name, seed, B)),
                           "settings": HORIZON["settings"]}
                    records = append(out, rec)
                    print(f"{HORIZON['task']} (paper horizon) {name} seed {seed} B {B}: {rec['loss']:+.4f} "
                          f"({rec['seconds']} s)", flush=True)
        horizon_table(read(out))
        return
    if not a.table:
        for task in a.tasks:
            configs = dict(CANDIDATES) if a.phase == "tune" else {**ROUND2, **references(task, tuned)} \
                if a.phase == "tune2" else held_out_configs(task, tuned, a.preset)
            bad = sorted(set(a.only or ()) - set(configs))
            if bad:
                raise SystemExit(f"unknown configuration {bad}; choose from {', '.join(configs)}")
            B = a.budget or (ROUND2_BUDGET if a.phase == "tune2" else LAPTOP.budget)[task]
            for seed in seeds:  # every configuration on a seed before the next seed: a partial sweep is paired
                for name in a.only or list(configs):
                    algo, opts = configs[name]
                    if (task, name, seed, B) in done:
                        continue
                    rec = {"name": name, **run_one(task, algo, opts, seed, B, run_dir=run_dir(task, name, seed, B))}
                    records = append(out, rec)
                    print(f"{task} {name} seed {seed} B {B}: {rec['loss']:+.4f} ({rec['seconds']} s)", flush=True)
    table(records, tuned, a.phase)
    why(records, a.preset)
    if a.phase == "held-out":
        verdict(records, tuned, a.preset)
    if a.phase == "tune":
        selection(records, tuned)
    if a.phase == "tune2":
        selection2(records, tuned)


if __name__ == "__main__":
    main()
