"""The study: selection, the reported numbers on constructed data, the
smoke study end to end with its report in a real headless Chromium, and a
killed study that resumes without redoing finished cells."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from codescape import io as cio
from codescape.study import definitions as sm
from codescape.study import plan as pl
from codescape.study import reproduce, run_study, scale
from codescape.study.cells import cell_dir
from codescape.study.results import OnDisk
from codescape.study.documents import report as write_report


def _row(algo, hp, seed, loss, task="t", pop=10):
    return {"task": task, "algo": algo, "hparams": hp, "population": pop, "seed": seed, "best_loss": loss}


def test_selection_picks_the_lowest_mean_confirmed_loss():
    rows = [
        _row("sgd", {"learning_rate": 0.1}, 0, -1.0), _row("sgd", {"learning_rate": 0.1}, 1, -0.2),   # mean -0.6
        _row("sgd", {"learning_rate": 0.01}, 0, -0.7), _row("sgd", {"learning_rate": 0.01}, 1, -0.6),  # mean -0.65
        _row("sgd", {"learning_rate": 1.0}, 0, -3.0), _row("sgd", {"learning_rate": 1.0}, 1, math.inf),  # a failed seed
        _row("cma-es", {"sigma": 0.2}, 0, -0.5, pop=50), _row("cma-es", {"sigma": 0.2}, 0, -0.9, pop=250),
        _row("cma-es", {"sigma": 0.4}, 0, -0.9, pop=50),  # ties with pop 250: the first in order wins
    ]
    best = sm.select_best(rows)
    assert best[("t", "sgd")]["hparams"] == {"learning_rate": 0.01}
    assert best[("t", "sgd")]["mean"] == pytest.approx(-0.65)
    assert best[("t", "sgd")]["std"] == pytest.approx(0.05)
    assert best[("t", "cma-es")]["population"] == 250 and best[("t", "cma-es")]["hparams"] == {"sigma": 0.2}


def test_improvement_margin_gap_and_efficiency_by_hand():
    L_init = -0.2
    # improvements: (L_init - L) / |L_init|
    assert sm.improvement(L_init, -0.6) == pytest.approx(2.0)
    assert sm.improvement(L_init, [-0.4, -0.3]) == pytest.approx([1.0, 0.5])
    assert sm.improvement(2.0, 1.0) == pytest.approx(0.5)
    # GC-PFO 2.0, next best 1.5: 33.3 % better; PFO 0.84: 58 % worse
    assert sm.margin(2.0, 1.5) == pytest.approx(1 / 3)
    assert sm.gap(2.0, 0.84) == pytest.approx(0.58)
    # sample efficiency: GC-PFO reached -0.6 with B = 100
    curves = [[(100, -0.1), (400, -0.5), (1600, -0.61), (3200, -0.7)],  # reaches at 1600 -> 16x
              [(100, -0.2), (800, -0.6), (3200, -0.65)],                 # reaches at 800 (<= target) -> 8x
              [(100, -0.2), (5000, -0.4)]]                               # never within 50x
    f = sm.efficiency_factor(curves, -0.6, 100)
    assert f["factors"] == [16.0, 8.0, None]
    assert f["median"] == pytest.approx(12.0) and f["reached"] == 2 and f["runs"] == 3
    assert f["max_factor"] == pytest.approx(50.0)
    assert sm.evaluations_to_reach([(10, 1.0)], 0.0) is None


def test_curve_band_holds_each_curve_after_its_points():
    e, m, lo, hi = sm.curve_band([[(10, -1.0), (30, -2.0)], [(10, -0.5), (20, -3.0)]])
    assert e.tolist() == [10, 20, 30]
    assert m.tolist() == pytest.approx([-0.75, -2.0, -2.5])
    assert lo.tolist() == [-1.0, -3.0, -3.0] and hi.tolist() == [-0.5, -1.0, -2.0]


def test_patterns_on_constructed_regions():
    rng = np.random.default_rng(0)
    q = np.linspace(0, 1, 20)
    rows = [{"quality": qi, "k90_raw": 2 + (i % 3), "ed_raw": 1 + 4 * qi + 0.01 * rng.normal(),
             "morphology_raw": 0.1 + 0.35 * qi} for i, qi in enumerate(q)]
    p = sm.patterns(rows, "raw", bins=5)
    assert p["k90_median"] == 3 and p["k90_min"] == 2 and p["k90_max"] == 4
    assert p["ed_slope"] == pytest.approx(4.0, abs=0.05)
    assert p["ed_spearman"] == pytest.approx(1.0)
    assert p["morph_low"] < 0.2 and p["morph_high"] > 0.4


def test_pattern_verdicts_come_from_block_bootstrap_intervals():
    rng = np.random.default_rng(1)
    n = 40
    q = np.linspace(0, 1, n)

    def rows(ed, morph, k90):
        return [{"quality": qi, "k90_raw": k, "ed_raw": e, "morphology_raw": m} for qi, e, m, k in zip(q, ed, morph, k90)]

    strong = sm.patterns(rows(1 + 4 * q + 0.1 * rng.normal(size=n), 0.1 + 0.4 * q, np.full(n, 2.0)), bins=4, dim=84)
    assert strong["verdict"] == {"1": "holds", "2": "holds", "3": "holds"}
    lo, hi = strong["ed_spearman_ci"]
    assert 0 < lo <= strong["ed_spearman"] <= hi
    against = sm.patterns(rows(5 - 4 * q + 0.1 * rng.normal(size=n), 0.5 - 0.4 * q, np.full(n, 60.0)), bins=4, dim=84)
    assert against["verdict"] == {"1": "does not hold", "2": "does not hold", "3": "does not hold"}
    noise = sm.patterns(rows(rng.normal(size=n), 0.3 + 0.05 * rng.normal(size=n), rng.integers(2, 30, n)), bins=4,
                        dim=84)
    assert noise["verdict"]["2"] == "inconclusive"  # a rho near 0 is no finding
    assert sm.verdict((float("nan"), 1.0)) == "inconclusive"


def test_a_selection_on_the_grid_edge_extends_the_grid_until_inside_or_the_limit():
    sc = dataclasses.replace(scale("smoke"), seeds=(0, 1), learning_rates=(0.01, 0.1), evo_sigmas=(0.2, 0.4, 0.8),
                             grid_extensions=2)
    cells = pl.benchmark_cells(sc, "locomotion_84")

    def rows(cells, loss):
        return [{"task": c.task, "algo": c.algo, "hparams": c.hparams, "population": c.population, "seed": c.seed,
                 "best_loss": loss(c)} for c in cells]

    # SGD: the larger the rate the better (edge at 0.1); Adam best at 0.01 (low edge); CMA-ES best inside;
    # GA: every value ties, so the first (0.2, an edge) is selected
    def loss(c):
        v = c.hparams.get("learning_rate", c.hparams.get("sigma"))
        if c.algo == "sgd":
            return -v
        if c.algo == "adam":
            return v
        return abs(v - 0.4) if c.algo == "cma-es" else 0.0
    new = pl.extensions(sc, "locomotion_84", rows(cells, loss), cells)
    got = sorted({(c.algo, json.dumps(c.hparams)) for c in new})
    assert got == [("adam", '{"learning_rate": 0.001}'), ("ga", '{"sigma": 0.1}'), ("sgd", '{"learning_rate": 1.0}')]
    assert {c.seed for c in new} == {0, 1}
    cells2 = cells + new
    cells3 = cells2 + pl.extensions(sc, "locomotion_84", rows(cells2, loss), cells2)
    assert {c.hparams.get("learning_rate") for c in cells3 if c.algo == "sgd"} == {0.01, 0.1, 1.0, 10.0}
    assert all(c.algo != "sgd" for c in pl.extensions(sc, "locomotion_84", rows(cells3, loss), cells3))  # limit 2


def test_a_resumed_study_selects_over_the_grids_extensions_too(tmp_path):
    sc = dataclasses.replace(scale("smoke"), learning_rates=(0.01, 0.1))
    t = "locomotion_84"

    def finish(cells):  # finished cells on disk, as an earlier run left them: SGD the better the larger its rate
        for c in cells:
            loss = -c.hparams["learning_rate"] if c.algo == "sgd" else 0.0
            cio.save_json(cell_dir(tmp_path, c) / "cell.json", {"id": c.id, "spec": c.spec(), "status": "done",
                                                                 "result": {"best_loss": loss}, "seconds": 0.0})

    finish(pl.benchmark_cells(sc, t))
    finish(pl.benchmark(sc, t, OnDisk(tmp_path)))  # the extension wave: SGD at 1.0
    sel = pl.selection(sc, [t], OnDisk(tmp_path))
    assert sel.get(t, "sgd")["hparams"] == {"learning_rate": 1.0}
    eff = [c for c in pl.efficiency_cells(sc, [t], sel) if c.algo == "sgd"]
    assert eff and all(c.hparams == {"learning_rate": 1.0} for c in eff)


def test_only_names_the_valid_choices():
    with pytest.raises(ValueError, match="benchmark.*locomotion_84"):
        pl.parse_only(["benchmarks"], scale("smoke"))
    with pytest.raises(ValueError, match="smoke, laptop, laptop-converged, paper"):
        scale("huge")
    parts, tasks = pl.parse_only(["ablation,locomotion_155"], scale("laptop"))
    assert parts == ("ablation",) and tasks == ("locomotion_155",)


def test_paper_grid_is_the_papers():
    sc = scale("paper")
    g = pl.grid(sc, "locomotion_84")
    assert sum(a == "sgd" for a, _, _ in g) == 10 and sum(a == "adam" for a, _, _ in g) == 10
    lrs = [hp["learning_rate"] for a, hp, _ in g if a == "adam"]
    assert lrs[-1] / lrs[0] == pytest.approx(1000.0)
    evo = {(a, hp["sigma"], p) for a, hp, p in g if a in ("cma-es", "ga")}
    assert len(evo) == 16 and {p for _, _, p in evo} == {50, 250}
    assert {p for a, _, p in pl.grid(sc, "manipulation_320") if a == "ga"} == {50, 500}
    assert len(pl.benchmark_cells(sc, "locomotion_84")) == (2 + len(pl.VARIANTS) + 20 + 16) * 5  # + codescape's variants


# a small study: one task, two parts, so killing and resuming it is cheap
TINY = dataclasses.replace(scale("smoke"), name="tiny", seeds=(0,), learning_rates=(0.1,), evo_sigmas=(0.3,))


def _numbers(result: dict) -> dict:
    """A cell's result without its timings, as JSON stores it."""
    return json.loads(json.dumps({k: v for k, v in result.items() if not k.endswith("seconds")}))


def test_killed_study_resumes_without_redoing_finished_cells(tmp_path):
    only = ["locomotion_84", "benchmark", "efficiency"]
    straight = run_study(TINY, tmp_path / "a", only=only, progress=False)
    assert not straight["failed"]
    with pytest.raises(KeyboardInterrupt):
        run_study(TINY, tmp_path / "b", only=only, progress=False, stop_after=3)
    parts, tasks = pl.parse_only(only, TINY)
    first = [c for c in pl.stage1(TINY, parts, tasks) if (cell_dir(tmp_path / "b", c) / "cell.json").exists()]
    assert len(first) == 3
    stamps = {c.id: (cell_dir(tmp_path / "b", c) / "cell.json").stat().st_mtime_ns for c in first}
    write_report(tmp_path / "b")  # an interim report says so, and how far each part has got
    progress = json.loads((tmp_path / "b" / "summary.json").read_text())["progress"]
    assert progress["finished"] == 3 < progress["planned"] and progress["parts"]["benchmark"][0] == 3
    assert "Not finished: this is an interim report, written when 3 of the" in (tmp_path / "b" / "report.md").read_text()
    resumed = run_study(TINY, tmp_path / "b", only=only, progress=False)
    assert sorted(resumed["cells"]) == sorted(straight["cells"])
    for c in first:  # finished cells were skipped, not redone
        assert (cell_dir(tmp_path / "b", c) / "cell.json").stat().st_mtime_ns == stamps[c.id]
    for k, rec in straight["cells"].items():
        assert _numbers(resumed["cells"][k]["result"]) == _numbers(rec["result"]), k
    with pytest.raises(ValueError, match="another scale"):
        run_study("laptop", tmp_path / "b", only=only, progress=False)


def test_a_terminated_study_stops_as_on_ctrl_c_and_says_so(tmp_path, capsys):
    """SIGTERM (``kill``, a scheduler; a background job ignores Ctrl-C) stops the driver as Ctrl-C
    does: ``failed.json`` written, what is kept said on stderr, the same command resuming."""
    import os
    import signal

    from codescape.study.runner import InProcess

    class Killed(InProcess):  # SIGTERM to this process as the first cell starts
        def run(self, root, cells, on_start=None):
            def start(c):
                if on_start is not None:
                    on_start(c)
                os.kill(os.getpid(), signal.SIGTERM)
            yield from super().run(root, cells, on_start=start)

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        run_study(TINY, tmp_path, only=["locomotion_84", "benchmark"], progress=False, executor=Killed())
    assert signal.getsignal(signal.SIGTERM) is before  # the old handler is back
    err = capsys.readouterr().err
    assert (tmp_path / "failed.json").exists() and "(interrupted: terminated (SIGTERM))" in err
    assert "the same command resumes" in err


def test_a_resumed_cell_counts_the_search_time_spent_before_its_interruption(tmp_path):
    from codescape.study.cells import Cell, cell_seconds, execute

    cell = Cell("optimize", "locomotion_84", {"steps": 50}, "cma-es", {"sigma": 0.3}, 0, 64, 16)
    first = execute(tmp_path, cell)
    (cell_dir(tmp_path, cell) / "cell.json").unlink()  # killed after the search, before the record
    again = execute(tmp_path, cell)  # resumes from the finished run's checkpoint
    assert again["result"]["best_loss"] == first["result"]["best_loss"]
    spent = first["result"]["search_seconds"]
    assert first["seconds"] >= spent and again["resumed_seconds"] == pytest.approx(spent, abs=1e-3)
    assert again["seconds"] >= again["resumed_seconds"] and cell_seconds(again) == again["seconds"]
    assert cell_seconds({**again, "seconds": 0.1}) >= again["result"]["search_seconds"]  # a record from before


def test_a_results_store_fills_as_cells_finish_and_a_rerun_from_it_computes_nothing(tmp_path, monkeypatch):
    import subprocess

    for k in ("GIT_AUTHOR_NAME", "GIT_COMMITTER_NAME"):
        monkeypatch.setenv(k, "codescape test")
    for k in ("GIT_AUTHOR_EMAIL", "GIT_COMMITTER_EMAIL"):
        monkeypatch.setenv(k, "test@localhost")
    repo = tmp_path / "repo"
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    store = repo / "results"
    tiny = dataclasses.replace(TINY, exploration_task="locomotion_84", learning_rates=(0.01, 0.1))
    only = ["locomotion_84", "benchmark", "designs", "exploration"]
    a = reproduce(tiny, tmp_path / "a", only=only, progress=False, results=store, commit=True)
    assert not a["failed"]
    assert len(list((store / "cells").rglob("cell.json"))) == len(a["cells"])
    assert not list(store.rglob("checkpoint.*")) and (store / "report.md").exists()
    # the grid has finished: the store keeps the t-SNE's designs, those of each selected setting, alone
    explored = {str(f.parent.relative_to(store / "cells")) for f in store.rglob("explored.npz")}
    ran = {str(f.parent.relative_to(tmp_path / "a" / "cells")) for f in (tmp_path / "a").rglob("explored.npz")}
    done = OnDisk(tmp_path / "a")
    best = pl.selection(tiny, ["locomotion_84"], done).best
    assert explored == {c.id for c in pl.exploration_cells(tiny, done, best)} and explored < ran
    log = subprocess.run(["git", "log", "--oneline"], cwd=repo, capture_output=True, text=True).stdout.splitlines()
    assert len(log) == len(a["cells"]) + 1  # one commit per finished cell, one for the report
    assert subprocess.run(["git", "status", "--porcelain"], cwd=repo, capture_output=True, text=True).stdout == ""
    b = reproduce(tiny, tmp_path / "b", only=only, progress=False, results=store)  # another machine, the store alone
    assert sorted(b["cells"]) == sorted(a["cells"])
    for k, rec in a["cells"].items():  # taken from the store, not recomputed
        assert (tmp_path / "b" / "cells" / k / "cell.json").read_bytes() == (store / "cells" / k / "cell.json").read_bytes()
        assert _numbers(b["cells"][k]["result"]) == _numbers(rec["result"])
    assert (tmp_path / "b" / "report.md").read_text() == (tmp_path / "a" / "report.md").read_text()
    assert f"All {len(a['cells'])} cells of the plan have finished." in (store / "report.md").read_text()
    kept = (store / "report.md").read_bytes()
    (tmp_path / "a" / "report.md").write_text("an older report")
    reproduce(tiny, tmp_path / "a", only=only, progress=False, results=store, report=False)
    assert (store / "report.md").read_bytes() == kept  # a run without a report leaves the store's alone


def test_the_eta_rates_each_kind_of_cell_by_its_own_finished_cells():
    from codescape.study.cells import Cell
    from codescape.study.runner import Progress

    run = Cell("optimize", "locomotion_84", {"steps": 100}, "gc-pfo", {}, 0, 1000, 16)
    init = Cell("init", "locomotion_84", {"steps": 100}, extra={"designs": 4})
    other = Cell("optimize", "locomotion_155", {"steps": 100}, "gc-pfo", {}, 0, 1000, 16)
    p = Progress(False)
    p.done(init, 30.0)  # mostly compiling: far more seconds per cost unit than a run
    assert p.eta([run]) is None  # no run has finished yet
    p.done(run, 10.0)
    assert p.eta([run, run]) == pytest.approx(20.0) and p.eta([init]) == pytest.approx(30.0)
    assert p.eta([other]) == pytest.approx(10.0)  # another task: the runs' rate
    p.slots = 2  # two cells at once: half the time
    assert p.eta([run, run]) == pytest.approx(10.0)


def test_paper_locomotion_scale_is_the_papers_protocol_on_the_locomotion_tasks():
    sc = scale("paper-locomotion")
    parts, tasks = pl.parse_only([], sc)
    assert tasks == ("locomotion_84", "locomotion_155") and sc.budget == {t: 50_000 for t in tasks}
    assert pl.grid(sc, "locomotion_84") == pl.grid(scale("paper"), "locomotion_84")
    assert pl.grid(sc, "locomotion_155") == pl.grid(scale("paper"), "locomotion_155")
    cells = pl.stage1(sc, parts, tasks)
    readings = [c for c in pl.readings_cells(sc, "locomotion_84")]
    assert {c.seed for c in readings} == {0, 1, 2} and {c.seed for c in pl.benchmark_cells(sc, "locomotion_84")} == {
        0, 1, 2, 3, 4}
    land = [c for c in cells if c.kind == "landscape"]
    assert [(c.task, c.extra["regions"], c.extra["samples"]) for c in land] == [
        ("locomotion_84", 1000, 100), ("locomotion_155", 1000, 200)]
    assert [c.algo for c in cells if c.kind == "optimize"][:2] == ["gc-pfo", "gc-pfo"]  # Locomotion_84's benchmark first
    assert cells[2].task == "locomotion_84" and sc.efficiency_tasks == ("locomotion_155",)
    sel = pl.Selection([{"task": t, "algo": a, "hparams": hp, "population": p, "seed": 0, "best_loss": -1.0}
                        for t in tasks for a, hp, p in pl.grid(sc, t)])
    eff = pl.efficiency_cells(sc, tasks, sel)
    assert {c.task for c in eff} == {"locomotion_155"} and {c.seed for c in eff} == {0, 1, 2}
    assert {c.budget for c in eff} == {500_000}


def test_the_ablation_runs_each_variants_own_ablation_and_w_o_p2_from_p():
    sc = scale("paper-locomotion")
    cells = pl.ablation_cells(sc)
    base = {"particles": sc.particles, "sigma": sc.sigma}
    got = {(c.algo, json.dumps(c.hparams, sort_keys=True)) for c in cells}
    want = {(a, json.dumps(base, sort_keys=True)) for a in pl.ABLATIONS}
    want.add(("gc-pfo-no-p2", json.dumps({**base, **pl.NO_P2_FROM_P}, sort_keys=True)))
    for v in pl.VARIANTS:
        want |= {(a, json.dumps({**base, **hp}, sort_keys=True)) for _, a, hp in pl.variant_ablation(v)}
    assert got == want and len(cells) == len(want) * len(sc.seeds)
    bench = {c.id for c in pl.benchmark_cells(sc, sc.ablation_task)}
    assert {c.id for c in cells if c.algo in pl.VARIANTS} <= bench  # the variant's own cells are the benchmark's


def test_the_report_lists_its_deviations_and_compares_with_the_committed_laptop_study(tmp_path):
    from codescape.study.documents import benchmark as db
    from codescape.study.documents.doc import Doc, markdown
    from codescape.study.summary import benchmark as sb
    from codescape.study.summary import provenance as sp
    from codescape.study.studyplan import StudyPlan
    from codescape.study.summary.context import Context, committed

    sc = scale("paper-locomotion")
    deviations = sp.deviations(sc, ("locomotion_84", "locomotion_155"))["deviations"]
    assert "efficiency_factor: 10 (paper scale: 1000)" in deviations
    assert not any(d.startswith("budget") for d in deviations)  # B is the paper scale's
    laptop = json.loads(Path("docs/results/laptop/summary.json").read_text())["benchmark"]["locomotion_84"]
    study = StudyPlan(sc, ("benchmark",), ("locomotion_84",), {})
    study.selection = pl.Selection([])  # a selection made by hand
    study.selection.best = {("locomotion_84", "gc-pfo"): {"mean": -0.7, "seeds": [0, 1, 2, 3, 4], "hparams": {"sigma": 0.2}}}
    ctx = Context(None, committed(sc.name), study, sc, ("benchmark",), ("locomotion_84",),
                  init={"locomotion_84": {"L_init": laptop["L_init"]}})
    summary = sb.compare(ctx, {"locomotion_84": {"margin": {"next": "adam", "margin": 0.05}}})
    doc = Doc(tmp_path)
    db.comparison(doc, {**summary, "tasks": ["locomotion_84"]}, sc)
    md = markdown(doc)
    assert summary["compared_with"] == "laptop" and "### Against the laptop scale" in md
    assert f"| locomotion_84 | GC-PFO | {laptop['selection']['gc-pfo']['mean']:.4g} (3 seeds) | -0.7 (5 seeds) |" in md
    assert f"{100 * laptop['margin']['margin']:.1f}% -> 5.0%" in md


def test_a_failing_cell_is_recorded_and_the_rest_finish(tmp_path):
    bad = dataclasses.replace(TINY, name="tiny-bad", particles=5)  # 5 does not divide GC-PFO's population (16)
    r = run_study(bad, tmp_path, only=["locomotion_84", "benchmark"], progress=False)
    assert r["failed"] and all("multiple of particles" in v["error"] for v in r["failed"].values())
    assert {json.loads(json.dumps(v["spec"]))["algo"] for v in r["failed"].values()} == {"gc-pfo", "pfo", *pl.VARIANTS}
    assert any(rec["spec"]["algo"] == "cma-es" for rec in r["cells"].values())
    assert json.loads((tmp_path / "failed.json").read_text()).keys() == r["failed"].keys()
    # a failure recorded for a cell that has finished since (rerun, or imported from a store) is dropped
    ok = next(k for k, rec in r["cells"].items() if rec["spec"]["algo"] == "cma-es")
    stale = {**r["failed"], ok: {**next(iter(r["failed"].values())), "id": ok}}
    (tmp_path / "failed.json").write_text(json.dumps(stale))
    again = run_study(bad, tmp_path, only=["locomotion_84", "benchmark"], progress=False)
    assert again["failed"].keys() == r["failed"].keys() and ok in again["cells"]
    assert json.loads((tmp_path / "failed.json").read_text()).keys() == r["failed"].keys()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def smoke_dir(tmp_path_factory):
    """The smoke study's directory, which the tests below fill part by part, as a user does
    with ``--only`` (each command resumes what the ones before it finished)."""
    return tmp_path_factory.mktemp("smoke")


#: the smoke study's first stage, a command per part and task (each well under a minute)
SMOKE_STEPS = (("benchmark", "locomotion_84"), ("benchmark", "manipulation_216"),
               ("ablation", "exploration", "readings"), ("landscape",))


@pytest.mark.xdist_group("smoke")
@pytest.mark.parametrize("only", SMOKE_STEPS, ids="+".join)
def test_smoke_study_runs_a_part_at_a_time(smoke_dir, only):
    from codescape.cli import main

    before = set(OnDisk(smoke_dir))
    assert main(["reproduce", "--scale", "smoke", "--out", str(smoke_dir), "--only", ",".join(only), "--no-report",
                 "--quiet"]) == 0
    new = {k: v for k, v in OnDisk(smoke_dir).items() if k not in before}
    assert new and not (smoke_dir / "report.md").exists()
    tasks = {v.task for v in new.values()}
    assert tasks <= ({o for o in only if o in scale("smoke").tasks} or set(scale("smoke").tasks)), tasks
    kinds = {v.kind for v in new.values()}
    assert kinds <= {"benchmark": {"optimize", "init", "timestep"}, "ablation": {"optimize", "init"},
                     "landscape": {"landscape", "init"}}[only[0]], kinds


@pytest.fixture(scope="module")
def smoke_study(smoke_dir):
    """The whole smoke study: what the part-by-part tests left, its second and third stages and
    the report (run alone, this fixture runs every cell)."""
    from codescape.cli import main

    assert main(["reproduce", "--scale", "smoke", "--out", str(smoke_dir), "--quiet"]) == 0
    return smoke_dir


@pytest.mark.xdist_group("smoke")
def test_smoke_study_writes_every_figure_table_and_the_report(smoke_study):
    out = smoke_study
    md = (out / "report.md").read_text()
    assert md.splitlines()[0] == "# Scale: smoke — codescape study report"
    for fig in ("benchmark", "efficiency", "exploration_tsne", "ablation", "eigenspectrum", "dimensionality",
                "coupling", "landscape_readings", "gcpfo_diagnostics"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 1000, fig
    for t in ("locomotion_84", "manipulation_216"):  # the smoke scale's tasks: one of each kind
        assert f"| {t} |" in md  # the benchmark and margin tables
        assert list((out / "cells" / t / "render").rglob("best.gif")), t
    for heading in ("Deviations from the paper's protocol", "Headline", "codescape's own variant", "Why the literal algorithm loses here",
                    "GC-PFO+ (codescape)'s own ablation", "GC-PFO w/o P2, k from P", "Sample efficiency", "Exploration",
                    "Ablation", "Landscape structure", "Time-step check",
                    "The choices the paper leaves open", "Best co-designs", "Failed cells", "Configuration",
                    "Every algorithm in the study, ranked", "Reproducibility: every reported loss",
                    "GC-PFO's held-out margin (mean)", "A converged time step (codescape, not the paper's)"):
        assert heading in md, heading
    s = json.loads((out / "summary.json").read_text())
    assert set(s["benchmark"]) == {"locomotion_84", "manipulation_216"}
    assert set(s["patterns"]["locomotion_84"]) == {"raw", "unit", "clipped"}
    # the time-step check: every algorithm's best design on the tasks with a refinement, at dt and dt / 2
    assert set(s["timestep"]) == {"locomotion_84"}
    assert all(set(v["losses"]) == {"1", "2"} for v in s["timestep"]["locomotion_84"].values())
    assert set(s["timestep"]["locomotion_84"]) == set(s["benchmark"]["locomotion_84"]["improvement"])
    at_dt = s["timestep"]["locomotion_84"]["gc-pfo"]["margin"]["1"]  # at the task's own step: the headline's margin
    assert at_dt["margin"] == pytest.approx(s["benchmark"]["locomotion_84"]["margin"]["margin"], rel=1e-9)
    assert not s["timestep_recorded_differs"]  # one process, one program: every design re-evaluates to its record
    assert not json.loads((out / "failed.json").read_text())
    # every reported design with its spread; each task's best and its best that holds, rendered
    st = s["stability"]
    assert st["measured"] == len(st["designs"]) > 0 and st["eps"] == 1e-12 and st["k"] == 16
    assert set(st["stable_margin"]) == {"locomotion_84", "manipulation_216"}
    assert {d["task"] for d in s["designs"]} == {"locomotion_84", "manipulation_216"}
    # the held-out part: every algorithm at its selection on seed 100, which no selection saw, with its checks
    ho = s["held_out"]
    assert set(ho) == {"locomotion_84", "manipulation_216"} and s["held_out_seeds"] == [100]
    assert all(set(ho[t]) == set(s["benchmark"][t]["selection"]) for t in ho)
    assert all(r["seeds"] == [100] and r["measured"] == 1 for t in ho for r in ho[t].values())
    assert all(set(r["timestep"]) >= {"2"} for r in ho["locomotion_84"].values())  # the refinable task's check
    assert "## Held-out seeds (codescape, not the paper's)" in md
    assert set(s["held_out_margins"]) == {"locomotion_84", "manipulation_216"}  # GC-PFO and the baselines on seed 100
    m = s["held_out_margins"]["locomotion_84"]["mean"]
    imps = {a: (s["benchmark"]["locomotion_84"]["L_init"] - r["mean"]) for a, r in ho["locomotion_84"].items()}
    nxt = max((a for a in imps if a in ("sgd", "adam", "cma-es", "ga")), key=imps.get)
    assert m["next"] == nxt and m["margin"] == pytest.approx((imps["gc-pfo"] - imps[nxt]) / abs(imps[nxt]))
    assert all(d["best"] or d["holds"] for d in s["designs"])
    # the convergence part (smoke: dt alone, the benchmark's own runs) on the checked task, judged four times finer
    cv = s["convergence"]
    assert set(cv) == {"locomotion_84"} and set(cv["locomotion_84"]["factors"]) == {"1"}
    assert all(len(r["designs"]) == r["planned"] == len(ho["locomotion_84"]) for r in cv["locomotion_84"]["factors"].values())
    assert cv["locomotion_84"]["converged"]["factor"] == 1
    # what the numbers rest on: the commit, the caveats, intervals, the grid's extensions
    assert "Report written at codescape commit" in md and "Caveats: the smoke scale" in md
    assert md.count("95% CI") >= 3 * 3 * len(s["benchmark"]) and set(s["patterns"]["locomotion_84"]["raw"]["verdict"]) == {"1", "2", "3"}
    assert s["grid_extensions"] and "Every extension:" in md  # smoke's 2-value grids: every selection is an edge
    rates = {float(d.name.split("=")[1]) for d in (out / "cells" / "locomotion_84" / "sgd").iterdir()}
    assert rates - {0.01, 0.1}, "no extended learning rate ran"


@pytest.mark.xdist_group("smoke")
def test_report_counts_time_step_designs_that_moved_on_another_build(smoke_study, tmp_path):
    root = tmp_path / "copy"
    shutil.copytree(smoke_study, root, ignore=shutil.ignore_patterns("checkpoint.*"))
    recs = [json.loads(p.read_text()) for p in sorted(root.glob("cells/locomotion_84/timestep/*/seed0/cell.json"))]
    # GC-PFO's design: it has one setting, so the change below cannot move a selection
    (rec,) = [r for r in recs if "/gc-pfo/" in r["spec"]["extra"].get("design", "")
              and r["spec"]["extra"]["factors"] == [2]]  # the time-step check's, not the convergence part's
    src = root / Path(rec["spec"]["extra"]["design"]).parent / "cell.json"
    r = json.loads(src.read_text())
    r["result"]["best_loss"] += 0.25  # as if its run had rounded another way, on another machine
    r["versions"]["platform"] = "another machine"
    src.write_text(json.dumps(r))
    write_report(root)
    (d,) = json.loads((root / "summary.json").read_text())["timestep_recorded_differs"]
    assert d["other_build"] and d["recorded"] - d["now"] == pytest.approx(0.25)
    md = (root / "report.md").read_text()
    assert "1 of the 1 were computed at another commit or on another machine" in md
    assert re.search(r"another machine: 1 cell(?!s)", md)  # the machines the cells ran on


@pytest.mark.xdist_group("smoke")
def test_the_store_packs_a_landscapes_regions_into_one_file_and_unpacks_them_as_they_were(smoke_study, tmp_path):
    from codescape.study import store as st

    cells, results, root = smoke_study / "cells", tmp_path / "store", tmp_path / "again"
    marks = sorted(cells.glob("*/landscape/*/*/cell.json"))
    assert marks
    for m in marks:
        st.export_cell(smoke_study, results, str(m.parent.relative_to(cells)), 0)
    assert len(list(results.rglob("regions.npz"))) == len(marks) and not list(results.rglob("regions/*"))
    assert st.import_cells(results, root) == len(marks)
    for m in marks:
        rel = m.parent.relative_to(smoke_study)
        files = sorted(p.relative_to(smoke_study / rel) for p in (smoke_study / rel / "regions").iterdir())
        assert files == sorted(p.relative_to(root / rel) for p in (root / rel / "regions").iterdir())
        assert all((smoke_study / rel / f).read_bytes() == (root / rel / f).read_bytes() for f in files)


@pytest.mark.xdist_group("smoke")
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(smoke_study):
    from playwright.sync_api import sync_playwright

    page_file = smoke_study / "report.html"
    n_figures = (smoke_study / "report.md").read_text().count("![")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync"])
        page = browser.new_page()
        page.goto(page_file.as_uri())
        page.wait_for_load_state("load")
        imgs = page.eval_on_selector_all(
            "img", "els => els.map(e => [e.complete, e.naturalWidth, e.getBoundingClientRect().width])")
        title = page.title()
        h1 = page.inner_text("h1")
        browser.close()
    assert title == "codescape study: smoke" and h1.startswith("Scale: smoke")
    assert len(imgs) == n_figures and n_figures >= 12
    assert all(done and nat > 0 and shown > 0 for done, nat, shown in imgs), imgs
