"""The fidelities of a task: the paper's time step and the converged one, by name."""

import dataclasses
import json
from pathlib import Path

import pytest

from codescape import tasks
from codescape.cli.options import make_task, parse_sets
from codescape.tasks.fidelity import CONVERGED, FIDELITIES

STORE = Path(__file__).parents[1] / "docs" / "results" / "laptop"

@pytest.mark.parametrize("name", sorted(CONVERGED))
def test_converged_is_the_measured_refinement_over_the_same_span_of_time(name):
    paper = tasks.make(name, steps=61)
    conv = tasks.make(name, fidelity="converged", steps=61)
    k = CONVERGED[name].factor
    assert conv.config == tasks.make(name, **tasks.refined(name, k, steps=61)).config
    assert conv.config.physics.dt == pytest.approx(paper.config.physics.dt / k)
    assert (conv.config.steps - 1) * conv.config.physics.dt == pytest.approx((paper.config.steps - 1) * paper.config.physics.dt)
    assert tasks.make(name, fidelity="paper", steps=61).config == paper.config


def test_the_cli_asks_for_it_with_set_and_a_wrong_name_lists_the_valid_ones():
    task = make_task("locomotion_84", parse_sets(["fidelity=converged", "steps=101"]))
    assert task.config.physics.dt == pytest.approx(0.004 / CONVERGED["locomotion_84"].factor)
    with pytest.raises(ValueError, match="valid fidelities: " + ", ".join(FIDELITIES)):
        tasks.make("locomotion_84", fidelity="fine")


def test_a_converged_task_refines_from_its_own_step():
    """The time-step check of a study at the converged fidelity runs a step finer again."""
    k = CONVERGED["locomotion_84"].factor
    finer = tasks.make("locomotion_84", **tasks.refined("locomotion_84", 2, fidelity="converged", steps=101))
    assert finer.config.physics.dt == pytest.approx(0.004 / (2 * k))
    assert finer.config.steps == 100 * 2 * k + 1


def test_the_converged_scale_searches_at_the_converged_step_and_checks_a_step_finer():
    from codescape.study import plan as pl
    from codescape.study import scale
    from codescape.study.jobs import task_of

    sc = scale("laptop-converged")
    assert sc.algorithms == scale("laptop").algorithms + ("guided-es", "sep-cma-es", "asebo")
    for name in sc.tasks:
        cell = pl.benchmark_cells(sc, name)[0]
        k = CONVERGED[name].factor
        laptop = tasks.make(name, **scale("laptop").tasks[name])
        task = task_of(cell)
        assert task.time_step == pytest.approx(laptop.time_step / k)
        assert (task.config.steps - 1) * task.time_step == pytest.approx((laptop.config.steps - 1) * laptop.time_step)
        finer = tasks.make(name, **tasks.refined(name, sc.timestep_factors[-1], **cell.task_config))
        assert finer.time_step == pytest.approx(laptop.time_step / (k * sc.timestep_factors[-1]))


def test_the_table_is_the_committed_laptop_store_s_verdict():
    """Each task's converged factor and verdict are those the laptop study's convergence part
    measured (its summary, which re-reporting the store reproduces)."""
    got = json.loads((STORE / "summary.json").read_text())["convergence"]
    assert set(got) == set(CONVERGED)
    for name, row in got.items():
        assert row["converged"] == {"factor": CONVERGED[name].factor, "holds": CONVERGED[name].holds}, name


def test_a_run_records_the_step_its_designs_were_found_at():
    from codescape.optim.runplan import plan_run

    task = tasks.make("locomotion_84", fidelity="converged", steps=21)
    record = plan_run(task, "cma-es", 32, 0, 16, False, 10, 100, {}).record()
    assert record["time_step"] == pytest.approx(0.004 / CONVERGED["locomotion_84"].factor)
    assert tasks.from_record("locomotion_84", record["task_config"]).config == task.config


def test_the_further_step_is_a_cell_of_its_own_beside_each_designs_check():
    """dt / 8 (``timestep_further``) leaves the check's cells, and so the designs that hold, as
    they are: one more cell per design, at the further factors only."""
    from codescape.study import plan as pl
    from codescape.study import scale

    sc = scale("paper-locomotion")
    sel = pl.Selection([{"task": t, "algo": a, "hparams": hp, "population": p, "seed": 0, "best_loss": -1.0}
                        for t in sc.tasks for a, hp, p in pl.grid(sc, t)])
    checks = [c for c in pl.timestep_cells(sc, list(sc.tasks), sel) if "design" in c.extra]
    further = pl.further_cells(sc, list(sc.tasks), sel)
    assert sc.timestep_further == (8,) and {tuple(c.extra["factors"]) for c in checks} == {(2, 4)}
    assert [c.extra["design"] for c in further] == [c.extra["design"] for c in checks]
    assert {tuple(c.extra["factors"]) for c in further} == {(8,)} and not {c.id for c in further} & {c.id for c in checks}
    assert pl.further_cells(scale("smoke"), ["locomotion_84"], sel) == []
    with pytest.raises(ValueError, match="repeats factors"):
        dataclasses.replace(sc, timestep_further=(4,))
