"""The study's pipeline (store -> results -> summary -> documents): a committed store reported
again gives its committed numbers; the summary of hand-made results has the numbers worked out
by hand; the documents are rendered from a summary alone."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from codescape import io as cio
from codescape.study import load_results, plan as pl, scale, store, summarise
from codescape.study.cells import Cell, cell_dir
from codescape.study.checks import spread_cell
from codescape.study.documents import render
from codescape.study.documents import benchmark as db
from codescape.study.documents.doc import Doc, markdown
from codescape.study.studyplan import StudyPlan
from codescape.study.summary import References, committed

FIXTURE = Path(__file__).parent / "data" / "smoke-store"
#: what a report records of where and when it was written, not of its results
PROVENANCE = {"commit", "machine", "machines", "configuration"}


def numbers(a, b, path="") -> list[str]:
    """Where the numbers (and strings) of ``a`` differ from, or are missing in, ``b``."""
    if isinstance(a, dict):
        return [d for k in a if k not in PROVENANCE
                for d in (numbers(a[k], b[k], f"{path}/{k}") if isinstance(b, dict) and k in b else [f"{path}/{k}: missing"])]
    if isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            return [f"{path}: {a!r} != {b!r}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in numbers(x, y, f"{path}[{i}]")]
    same = a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
    return [] if same else [f"{path}: {a!r} != {b!r}"]


def test_a_committed_store_reported_again_gives_its_committed_numbers(tmp_path):
    """The smoke study's store (``tests/data/smoke-store``: its cells written at bb9e246, the
    stability part's cells and the second rendering after; its summary by the current code, which
    equalled bb9e246's in every number that summary had): copied into a fresh study directory and
    summarised again, every number of its ``summary.json``."""
    root = store.checkout(FIXTURE, tmp_path / "study")
    got = summarise(load_results(root), committed("smoke"))
    want = cio.load_json(FIXTURE / "summary.json")
    assert not numbers(want, got)
    assert got["progress"]["finished"] == got["progress"]["planned"] == 126


# ------------------------------------------------------------------ hand-made results

T = "locomotion_84"
#: two more tasks, alike but for GC-PFO's loss (margins 2 and 5 against T's 3: their mean is not
#: their median) and GA's stability medians (seeds -0.15, -0.15, -0.09: mean -0.13, median -0.15)
OTHER = {"locomotion_155": 0.05, "manipulation_216": -0.1}
TASKS = (T, *OTHER)
SC = dataclasses.replace(scale("smoke"), name="hand", tasks={t: {"steps": 50} for t in TASKS},
                         budget={t: 64 for t in TASKS}, population={t: 16 for t in TASKS},
                         seeds=(0, 1, 2), learning_rates=(0.01, 0.1), evo_sigmas=(0.2,),
                         evo_populations={t: (16,) for t in TASKS}, grid_extensions=0, efficiency_factor=10,
                         efficiency_seeds=(0, 1, 2), timestep_factors=())
L_INIT = -0.2
#: each algorithm's confirmed best per setting (every seed alike); improvement = (L_init - L) / 0.2
LOSSES = {("gc-pfo", None): -0.3,                         # improvement +0.50
          ("pfo", None): -0.2, ("gc-pfo+", None): -0.2,   # 0.00
          ("sgd", 0.01): -0.1, ("sgd", 0.1): -0.05,       # -0.50 (selected: the lower mean), -0.75
          ("adam", 0.01): 0.0, ("adam", 0.1): 0.0,         # -1.00 (a tie: the first in grid order)
          ("cma-es", 0.2): -0.12,                          # -0.40
          ("ga", 0.2): -0.15}                              # -0.25: the next best baseline, below zero
#: the efficiency runs' confirmed best-so-far per seed; GC-PFO's final loss (the target) is -0.3, B = 64
CURVES = {"sgd": [[(64, -0.3)], [(64, -0.2), (128, -0.31)], [(64, -0.2), (384, -0.3)]],  # 1, 2, 6 x B
          "adam": [[(640, -0.1)]] * 3,                                                     # never
          "cma-es": [[(64, -0.31)]] * 3,                                                   # 1 x B
          "ga": [[(640, -0.3)], [(640, -0.2)], [(640, -0.2)]]}                             # 10 x B, once


def _finish(root: Path, cell: Cell, result: dict):
    cio.save_json(cell_dir(root, cell) / "cell.json", {"id": cell.id, "spec": cell.spec(), "status": "done",
                                                       "result": result, "seconds": 60.0, "versions": {}})


def _run_result(loss, curve=None):
    return {"best_loss": loss, "found_best_loss": loss - 0.01, "found_loss": loss - 0.01, "evaluations": 64,
            "curve": curve or [(64, loss)], "search_seconds": 1.0}


@pytest.fixture
def hand_made(tmp_path):
    root = tmp_path / "hand"
    parts, tasks = ("benchmark", "efficiency", "stability"), TASKS
    cio.save_json(root / "study.json", {"scale": SC.record(), "versions": {}, "executor": "in-process", "pack": 0,
                                        "only": {"parts": list(parts), "tasks": list(tasks)}})
    for c in pl.init_cells(SC, tasks):
        _finish(root, c, {"L_init": L_INIT, "losses": [L_INIT], "nominal_loss": -0.1})
    for c in (c for t in TASKS for c in pl.benchmark_cells(SC, t)):
        v = c.hparams.get("learning_rate", c.hparams.get("sigma")) if pl.tuned_of(c.algo) else None
        _finish(root, c, _run_result(LOSSES[(c.algo, v)] + (OTHER.get(c.task, 0.0) if c.algo == "gc-pfo" else 0.0)))
    sel = pl.selection(SC, tasks, load_results(root))
    for c in pl.efficiency_cells(SC, tasks, sel):
        _finish(root, c, _run_result(min(L for _, L in CURVES[c.algo][c.seed]), CURVES[c.algo][c.seed]))
    for c in pl.stability_cells(SC, parts, tasks, sel):  # every design holds but GA's: median -0.17, spread 0.04,
        src = load_results(root).row(c.extra["design"].removeprefix("cells/").removesuffix("/best.npz"))
        L = src.best_loss  # and GA's designs give -0.17 where the copies ran (another machine than their runs')
        spread = {"median": -0.17, "low": -0.19, "high": -0.15} if src.algo == "ga" else {"median": L, "low": L, "high": L}
        if src.task != T:  # the other tasks: every design holds, GA's third seed's copies lie higher
            m = L + (0.06 if src.algo == "ga" and src.seed == 2 else 0.0)
            spread = {"median": m, "low": m, "high": m}
        ga_here = src.algo == "ga" and src.task == T
        _finish(root, c, {"source": c.extra["design"], "loss": -0.17 if ga_here else L, **spread, "diverged": False,
                          "losses": [], "eps": 1e-12, "k": 16, "seed": c.seed})
    return summarise(load_results(root), References())


def test_the_summary_of_hand_made_results_has_the_numbers_worked_out_by_hand(hand_made):
    s = hand_made
    b = s["benchmark"][T]
    assert b["L_init"] == L_INIT
    assert b["improvement"] == pytest.approx({"gc-pfo": 0.5, "pfo": 0.0, "gc-pfo+": 0.0, "sgd": -0.5, "adam": -1.0,
                                              "cma-es": -0.4, "ga": -0.25})
    assert b["selection"]["sgd"]["hparams"] == {"learning_rate": 0.01}
    assert b["selection"]["adam"]["hparams"] == {"learning_rate": 0.01}  # a tie: the first in grid order
    # the margin over the next best baseline (GA, improvement -0.25): (0.5 - -0.25) / |-0.25| = +300%
    assert b["margin"]["next"] == "ga" and b["margin"]["margin"] == pytest.approx(3.0)
    assert b["margin"]["minus_paper_points"] == pytest.approx(300.0 - 29.0)
    # every seed alike: resampling or dropping a seed cannot move the margin
    r = b["margin"]["robust"]["mean"]
    assert r["margin"] == pytest.approx(3.0) and r["next"] == "ga" and r["ci"] == pytest.approx([3.0, 3.0])
    assert r["loo"] == pytest.approx([3.0, 3.0]) and not r["one_seed_decides"]
    assert {t: s["benchmark"][t]["margin"]["margin"] for t in OTHER} == pytest.approx({"locomotion_155": 2.0,
                                                                                        "manipulation_216": 5.0})
    assert s["margin_mean"] == pytest.approx(10 / 3)  # the mean of 3, 2 and 5 (their median is 3)
    # the variant: (0 - -0.25) / 0.25 over GA, (0 - 0.5) / 0.5 over literal GC-PFO
    assert b["variant_margin"]["gc-pfo+"] == pytest.approx(1.0)
    assert b["variant_over_literal"]["gc-pfo+"] == pytest.approx(-1.0)
    assert b["rows"]["sgd"]["found_mean"] == pytest.approx(-0.11)
    # SGD and Adam sit on the low edge of their two-value grids (no extension at this scale); CMA-ES and GA
    # have one value each: no edge
    assert s["selections_on_an_edge"] == {"edge": 6, "tuned": 12}  # 2 of 4 on each of the three tasks
    assert b["rows"]["sgd"]["edge"] and not b["rows"]["ga"]["edge"]
    # evaluations / B to reach GC-PFO's final loss, the median over the seeds that reached it
    e = s["efficiency"][T]
    assert s["efficiency_targets"][T] == pytest.approx(-0.3)
    assert e["sgd"]["factors"] == [1.0, 2.0, 6.0] and e["sgd"]["median"] == 2.0  # the mean would be 3
    assert e["adam"]["median"] is None and e["adam"]["reached"] == 0 and e["adam"]["max_factor"] == 10.0
    assert e["cma-es"]["median"] == 1.0
    assert e["ga"]["factors"] == [10.0, None, None] and e["ga"]["median"] == 10.0 and e["ga"]["reached"] == 1
    # the stability part: GA's three designs are marked; the headline on the medians: GA's improvement
    # (-0.2 - -0.17) / 0.2 = -0.15, still the next best: (0.5 - -0.15) / 0.15
    st = s["stability"]
    assert st["selected"][T]["ga"] == {"unstable": 3, "measured": 3, "of": 3, "median_mean": pytest.approx(-0.17)}
    assert st["selected"][T]["sgd"]["unstable"] == 0 and st["unstable"] == 3
    assert st["measured"] == 63  # 7 algorithms x 3 seeds x 3 tasks
    assert st["selected"]["locomotion_155"]["ga"]["median_mean"] == pytest.approx(-0.13)  # the mean over the seeds
    assert st["stable_margin"][T]["next"] == "ga" and st["stable_margin"][T]["margin"] == pytest.approx(0.65 / 0.15)
    assert s["progress"]["finished"] == s["progress"]["planned"]
    assert s["minutes"][T]["runs (benchmark, ablation, readings)"] == pytest.approx(27.0)  # 9 settings x 3 seeds x 1 min
    assert s["minutes"][T]["time-step check, efficiency and bounds"] == pytest.approx(12.0)


#: the held-out runs' confirmed bests per seed (100, 101, 102): GC-PFO's mean is lowest, GA's median
HELD = {"gc-pfo": [-0.9, -0.1, -0.2], "ga": [-0.3, -0.25, 0.0]}


def _loss_of(c: Cell) -> float:
    """The hand-made confirmed best of a benchmark cell's setting (:data:`LOSSES`)."""
    return LOSSES[(c.algo, c.hparams.get("learning_rate", c.hparams.get("sigma")) if pl.tuned_of(c.algo) else None)]


def _benchmark_on_t(root: Path, sc, parts):
    """A study of ``parts`` on task ``T`` whose ``L_init`` and benchmark have finished (:data:`LOSSES`)."""
    cio.save_json(root / "study.json", {"scale": sc.record(), "versions": {}, "executor": "in-process", "pack": 0,
                                        "only": {"parts": list(parts), "tasks": [T]}})
    for c in pl.init_cells(sc, [T]):
        _finish(root, c, {"L_init": L_INIT, "losses": [L_INIT], "nominal_loss": -0.1})
    for c in pl.benchmark_cells(sc, T):
        _finish(root, c, _run_result(_loss_of(c)))


def test_the_held_out_part_reads_each_selection_on_seeds_it_never_saw(tmp_path):
    """Each algorithm's selected setting on the held-out seeds: its losses in seed order, their mean
    (GC-PFO's -0.4 is the lowest) and median (GA's -0.25 is the lowest: one seed of GC-PFO's carries
    its mean), the selection's mean beside them, the designs whose spread is marked."""
    root, parts = tmp_path / "held", ("benchmark", "held-out")
    sc = dataclasses.replace(SC, held_out_seeds=(100, 101, 102))
    _benchmark_on_t(root, sc, parts)
    held = StudyPlan(sc, parts, [T], load_results(root)).held_out
    runs = {c.best: c for c in held if c.kind == "optimize"}
    assert {c.seed for c in runs.values()} == {100, 101, 102} and not {c.seed for c in runs.values()} & set(sc.seeds)
    for c in runs.values():
        _finish(root, c, _run_result(HELD.get(c.algo, [-0.05] * 3)[c.seed - 100]))
    for c in (c for c in held if c.kind == "stability"):  # GA's seed-101 design spreads: marked
        src = runs[c.extra["design"]]
        L = HELD.get(src.algo, [-0.05] * 3)[src.seed - 100]
        high = L + (0.1 if (src.algo, src.seed) == ("ga", 101) else 0.0)
        _finish(root, c, {"source": c.extra["design"], "loss": L, "median": L, "low": L, "high": high,
                          "diverged": False, "losses": [], "eps": 1e-12, "k": 16, "seed": c.seed})
    s = summarise(load_results(root), References())
    ho = s["held_out"][T]
    assert ho["gc-pfo"]["seeds"] == [100, 101, 102] and ho["gc-pfo"]["losses"] == [-0.9, -0.1, -0.2]
    assert ho["gc-pfo"]["mean"] == pytest.approx(-0.4) and ho["gc-pfo"]["median"] == pytest.approx(-0.2)
    assert ho["ga"]["mean"] == pytest.approx(-0.55 / 3) and ho["ga"]["median"] == pytest.approx(-0.25)
    assert ho["ga"]["selected_mean"] == pytest.approx(-0.15) and ho["ga"]["hparams"] == {"sigma": 0.2}
    assert (ho["ga"]["unstable"], ho["ga"]["measured"], ho["gc-pfo"]["unstable"]) == (1, 3, 0)
    assert s["held_out_winners"][T] == {"mean": "gc-pfo", "median": "ga"} and s["held_out_seeds"] == [100, 101, 102]
    assert set(ho) == set(s["benchmark"][T]["selection"])  # every algorithm of the study
    # GC-PFO's held-out margin over the next best paper baseline, L_init -0.2: on the means GC-PFO improves
    # (-0.2 - -0.4) / 0.2 = 1, GA (-0.2 - -0.55 / 3) / 0.2 = -1 / 12 (SGD, Adam, CMA-ES -0.75): (1 + 1/12) / (1/12) = 13;
    # on the medians GC-PFO 0, GA 0.25: -100%; without seed 100 GC-PFO's mean is -0.15 against GA's -0.125,
    # (-0.25 + 0.375) / 0.375 = +33%, without seed 101 (1.75 + 0.25) / 0.25 = +800%: no seed flips the mean's sign
    hm = s["held_out_margins"][T]
    assert hm["mean"]["next"] == "ga" and hm["mean"]["margin"] == pytest.approx(13.0)
    assert hm["mean"]["loo"] == pytest.approx([1 / 3, 8.0]) and not hm["mean"]["one_seed_decides"]
    assert hm["median"]["next"] == "ga" and hm["median"]["margin"] == pytest.approx(-1.0)
    assert s["progress"]["finished"] == s["progress"]["planned"]
    md = markdown(render(json.loads(json.dumps(s))))
    assert "## Held-out seeds (codescape, not the paper's)" in md and "(lowest mean)" in md
    line = [ln for ln in md.splitlines() if ln.startswith(f"| {T} | GC-PFO | ")][0]  # the headline's line
    assert "| GC-PFO (-0.4) | 1300.0% [" in line and "| GA (-0.25) | -100.0% [" in line and line.endswith(
        " | 7 algorithms, 3 to 3 of 3 seeds each |")


def test_one_seed_left_out_can_flip_a_margin_and_the_report_says_so():
    """L_init = -1, so an improvement is -1 - L. GC-PFO: -3 on every seed (improvement 2); the
    baseline A: -2, -2, -4.5 (mean -2.83, improvement 1.83): a margin of (2 - 1.83) / 1.83 = +9.1%;
    without seed 2, A's improvement is 1 (+100%), without seed 0 it is 2.25 (-11.1%): one seed
    decides the sign. On the medians (A: -2, improvement 1) the margin is +100%, and without seed 0
    (median -3.25) -11.1% again. B (-1.5 on every seed, improvement 0.5) is never the next best."""
    from codescape.study import definitions as sm

    gc, base = {0: -3.0, 1: -3.0, 2: -3.0}, {"a": {0: -2.0, 1: -2.0, 2: -4.5}, "b": {0: -1.5, 1: -1.5, 2: -1.5}}
    r = sm.robust_margin(-1.0, gc, base, "mean")
    assert r["next"] == "a" and r["margin"] == pytest.approx(1 / 6 / (11 / 6))
    assert r["loo"] == pytest.approx([-1 / 9, 1.0]) and r["one_seed_decides"]
    assert r["ci"][0] < 0 < r["ci"][1]  # the interval over resampled seeds straddles zero
    m = sm.robust_margin(-1.0, gc, base, "median")
    assert m["margin"] == pytest.approx(1.0) and m["loo"] == pytest.approx([-1 / 9, 1.0]) and m["one_seed_decides"]
    steady = sm.robust_margin(-1.0, gc, {"b": base["b"]}, "mean")
    assert steady["ci"] == pytest.approx([3.0, 3.0]) and not steady["one_seed_decides"]  # over B alone: (2 - 0.5) / 0.5
    s = {"benchmark": {T: {"margin": {"robust": {"mean": r, "median": m}}}}}
    doc = Doc(Path("."))
    db._seeds(doc, s)
    assert f"One seed decides the sign of the margin on {T} (the mean and the median)" in markdown(doc)


def test_held_out_mean_and_median_count_a_failed_run_as_the_worst():
    from codescape.study import definitions as sm

    assert sm.held_out_stats([-0.3, -0.1, -0.2, -0.9, -0.25]) == pytest.approx({"mean": -0.35, "median": -0.25})
    assert sm.held_out_stats([-0.3, float("nan"), -0.2]) == {"mean": math.inf, "median": -0.2}
    with pytest.raises(ValueError, match="overlap the seeds"):
        dataclasses.replace(SC, held_out_seeds=(2, 100))


def test_the_documents_are_rendered_from_a_summary_alone(hand_made, tmp_path):
    s = json.loads(json.dumps(hand_made))  # as summary.json holds it
    md = markdown(render(s))
    assert md.splitlines()[0] == "# Scale: hand — codescape study report"
    head = md.index("## Headline")
    assert head < md.index("## What was run") < md.index("## Benchmark") < md.index("## Configuration, versions")
    assert f"| {T} | 50.0% | GA -25.0% | 300.0% | 433.3% (next best GA) | 29% (GA) | +271.0 points |" in md
    assert "| -0.3 ± 0 | -0.31 | 50.0% | — | 0 of 3 |" in md  # GC-PFO's row: no design marked
    assert "3 of the 63 reported designs spread wider than 1e-06" in md
    assert "-0.15 | -0.17 | -0.17 | -0.19 | -0.15 | no |" in md  # recorded by its run, where the copies ran
    assert "3 of the 63 designs gave the stability part, evaluated alone again, another loss" in md
    assert "holds the recorded loss for 3 of them" in md
    assert "| locomotion_84 | SGD | 2x | 3/3 | seed 0: 1x, seed 1: 2x, seed 2: 6x |" in md
    assert "| locomotion_84 | GA | 10x | 1/3 | seed 0: 10x, seed 1: never, seed 2: never |" in md
    assert "| locomotion_84 | Adam | > 10x (never) | 0/3 |" in md
    s["benchmark"][T]["margin"].update(margin=0.123, minus_paper_points=-16.7)  # a section shows what the summary says
    assert f"| {T} | 50.0% | GA -25.0% | 12.3% | 433.3% (next best GA) | 29% (GA) | -16.7 points |" in markdown(render(s))


@pytest.mark.parametrize("summary, reading", [
    (FIXTURE / "summary.json", "the 'smoke' scale (B = 48 evaluations per run, 1 seed) is a plumbing check"),
    (Path("docs/results/laptop/summary.json"), "the 'laptop' scale (B = "),
    (Path("docs/results/paper-locomotion/summary.json"), "runs the paper's tasks at the paper's sizes"),
])
def test_every_report_opens_with_what_its_scale_can_show_and_defines_its_headline_terms(summary, reading):
    md = markdown(render(cio.load_json(Path(__file__).parents[1] / summary)))
    first = md.split("\n\n")[1]
    assert first.startswith("What this report can show: ") and reading in first, first
    if "laptop" in str(summary):
        assert "is the study reduced" in first and "cannot confirm or refute the paper's numbers" in first
    head = md[md.index("## Headline"):]
    assert head.index("An algorithm's improvement is (L_init - L) / |L_init|") < head.index("| task |")
    assert "on an edge when" in head[:head.index("| task |")]


def test_the_convergence_part_judges_each_candidate_step_on_the_designs_found_at_it(tmp_path):
    """Factor 1 reuses the benchmark's runs: every design moves 1% four times finer but GC-PFO's, which
    move 30% and are not chaotic, so dt does not hold. At dt / 2 every design moves 1.5% but CMA-ES
    seed 0's, 20%, which its spread marks chaotic: dt / 2 holds and is the converged step."""
    from codescape.study import convergence as cv

    root, parts = tmp_path / "conv", ("benchmark", "convergence")
    sc = dataclasses.replace(SC, timestep_factors=(2,), convergence_factors=(1, 2))
    _benchmark_on_t(root, sc, parts)
    runs = StudyPlan(sc, parts, [T], load_results(root)).convergence
    assert set(runs) == {1, 2} and len(runs[1]) == len(runs[2]) == 7 * 3  # every algorithm, every seed
    assert all(c.id in load_results(root) for c in runs[1])  # the benchmark's own runs
    assert all(c.task_config["steps"] == 99 and c.extra == {"refined": 2} for c in runs[2])
    for k, cs in runs.items():
        for c in cs:
            L = _loss_of(c)
            if k == 2:
                _finish(root, c, _run_result(L))
            move = (0.3 if c.algo == "gc-pfo" else 0.01) if k == 1 else (0.2 if (c.algo, c.seed) == ("cma-es", 0) else 0.015)
            _finish(root, cv.finer_cell(c), {"losses": {"1": L, "4": L * (1 - move)}, "source": c.best})
            high = L + (1e-3 if k == 2 and (c.algo, c.seed) == ("cma-es", 0) else 0.0)
            _finish(root, spread_cell(sc, c), {"source": c.best, "loss": L, "median": L, "low": L, "high": high,
                                               "diverged": False, "losses": [], "eps": 1e-12, "k": 16, "seed": c.seed})
    s = summarise(load_results(root), References())
    g = s["convergence"][T]
    one, two = g["factors"]["1"]["verdict"], g["factors"]["2"]["verdict"]
    assert one["median"] == pytest.approx(0.01) and len(one["outliers"]) == 3 and not one["holds"]
    assert {g["factors"]["1"]["designs"][i]["algo"] for i in one["outliers"]} == {"gc-pfo"}
    assert two["median"] == pytest.approx(0.015) and not two["outliers"] and two["holds"]
    assert g["converged"] == {"factor": 2, "holds": True} and s["convergence_finer"] == 4
    md = markdown(render(json.loads(json.dumps(s))))
    assert "## A converged time step (codescape, not the paper's)" in md
    assert "| dt | 21 of 21 | 1.0% | 18 of 21 | GC-PFO seed 0, GC-PFO seed 1, GC-PFO seed 2 | no |" in md
    assert "| dt / 2 | 21 of 21 | 1.5% | 20 of 21 | — | yes |" in md and "Converged step: dt / 2" in md


def test_the_converged_step_is_named_once_the_steps_it_rests_on_are_measured():
    from codescape.study.summary.convergence import _converged

    holds, fails = {"holds": True, "within": 3, "designs": 3}, {"holds": False, "within": 1, "designs": 3}
    row = lambda v, n=3: {"designs": [{}] * n, "planned": 3, "verdict": v}  # noqa: E731
    assert _converged({"1": row(holds), "2": {"designs": [], "planned": 3}}) == {"factor": 1, "holds": True}
    assert _converged({"1": row(fails), "2": row(holds, 2)}) is None  # dt / 2 not measured in full
    assert _converged({"1": row(fails), "2": row(holds), "4": {"designs": [], "planned": 3}}) == {"factor": 2,
                                                                                                "holds": True}
    assert _converged({"1": row(fails), "2": row({**fails, "within": 2})}) == {"factor": 2, "holds": False}
