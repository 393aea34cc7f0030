"""Cells start only after the cells they read from: the in-process executor and the
study's driver. The same checks on a real Ray cluster, with both storages, are in
``test_cluster.py``; the batches are built here so that both files run the same ones."""

from __future__ import annotations

import json

import pytest

from codescape.study import run_study
from codescape.study.cells import Cell, is_done, requires
from codescape.study.runner import InProcess
from codescape.study.schedule import InputFailed, PlanError, Waits

# a small optimisation cell and the two kinds of cell that read its best design
TASK = {"steps": 50}
RUN = Cell("optimize", "locomotion_84", TASK, "cma-es", {"sigma": 0.3}, 0, 64, 16)
BAD = Cell("optimize", "locomotion_84", TASK, "gc-pfo", {"particles": 5}, 0, 64, 16)  # 5 does not divide 16: raises


def readers(src: Cell) -> list[Cell]:
    """A stability and a time-step check of ``src``'s best design."""
    design = f"cells/{src.id}/best.npz"
    return [Cell("stability", src.task, TASK, seed=0, extra={"design": design, "k": 2, "eps": 1e-12}),
            Cell("timestep", src.task, TASK, seed=0, extra={"design": design, "factors": [2]})]


def run_batch(executor, root, cells):
    """Run ``cells`` through ``executor``; return (finished ids, failures by id, the start order,
    and each started cell's sources that had not finished when it started)."""
    started, early = [], []

    def on_start(c):
        started.append(c.id)
        early.extend((c.id, src) for src in requires(c).values() if not (root / "cells" / src / "cell.json").exists())

    done, failed = [], {}
    for c, rec, fail in executor.run(root, cells, on_start=on_start):
        if rec is not None:
            done.append(c.id)
        else:
            failed[c.id] = fail
    return done, failed, started, early


def check_readers_wait_for_their_source(executor, root):
    """The readers come first in the batch, their source last: each starts after it, and reads it."""
    batch = [*readers(RUN), RUN]
    done, failed, started, early = run_batch(executor, root, batch)
    assert not failed, {k: v["error"] for k, v in failed.items()}
    assert early == [] and started[0] == RUN.id and sorted(done) == sorted(c.id for c in batch)
    st = json.loads((root / "cells" / batch[0].id / "cell.json").read_text())["result"]
    run = json.loads((root / "cells" / RUN.id / "cell.json").read_text())["result"]
    assert st["loss"] == pytest.approx(run["best_loss"], rel=1e-12)  # the design it read is the run's


def check_readers_of_a_failed_cell_fail_unrun(executor, root):
    batch = [*readers(BAD), BAD]
    done, failed, started, early = run_batch(executor, root, batch)
    assert done == [] and started == [BAD.id] and set(failed) == {c.id for c in batch}
    assert "multiple of particles" in failed[BAD.id]["error"]
    for c in readers(BAD):
        f = failed[c.id]
        assert f["attempts"] == 0 and f["error"].startswith("InputFailed") and BAD.id in f["error"] and c.id in f["error"]
        assert not is_done(root, c)


def check_a_reader_without_its_source_is_a_planning_error(executor, root):
    reader = readers(RUN)[0]
    started = []
    with pytest.raises(PlanError) as e:
        list(executor.run(root, [reader, BAD], on_start=lambda c: started.append(c.id)))
    assert reader.id in str(e.value) and RUN.id in str(e.value) and started == []  # nothing ran


def test_in_process_readers_wait_for_their_source(tmp_path):
    check_readers_wait_for_their_source(InProcess(), tmp_path)


def test_in_process_readers_of_a_failed_cell_fail_unrun(tmp_path):
    check_readers_of_a_failed_cell_fail_unrun(InProcess(), tmp_path)


def test_in_process_a_reader_without_its_source_is_a_planning_error(tmp_path):
    check_a_reader_without_its_source_is_a_planning_error(InProcess(), tmp_path)


def test_a_source_finished_before_the_batch_counts_as_finished(tmp_path):
    (tmp_path / "cells" / RUN.id).mkdir(parents=True)
    (tmp_path / "cells" / RUN.id / "cell.json").write_text("{}")
    reader = readers(RUN)[0]
    assert requires(reader) == {f"cells/{RUN.id}/best.npz": RUN.id}
    w = Waits(tmp_path, [reader])
    assert w.ready(reader) and w.lost(reader) is None and w.take([reader]) == reader
    w = Waits(tmp_path, [readers(BAD)[0], BAD])  # BAD is in the batch: its reader waits, then is lost
    assert w.take([readers(BAD)[0]]) is None
    w.failed(BAD)
    assert isinstance(w.lost(readers(BAD)[0]), InputFailed)
    with pytest.raises(ValueError, match="not a file of another cell"):
        requires(Cell("render", "t", extra={"design": "best.npz"}))


class _LosesItsCluster(InProcess):
    """An executor whose cluster goes away while its second cell finishes (as a Ray head that dies)."""

    def run(self, root, cells, on_start=None):
        for i, item in enumerate(super().run(root, cells, on_start)):
            if i == 1:
                raise ConnectionError("the cluster went away")
            yield item


def test_a_driver_that_cannot_go_on_says_why_and_what_it_keeps(tmp_path, capfd):
    import dataclasses

    from codescape.study import scale

    tiny = dataclasses.replace(scale("smoke"), name="tiny", seeds=(0,), learning_rates=(0.1,), evo_sigmas=(0.3,))
    only = ["locomotion_84", "benchmark"]
    with pytest.raises(ConnectionError):
        run_study(tiny, tmp_path, only=only, executor=_LosesItsCluster(), progress=False)
    err = capfd.readouterr().err
    kept = len(list((tmp_path / "cells").rglob("cell.json")))
    assert kept == 2  # the first cell, and the second, whose record the lost cluster never handed over
    assert f"[study] stopped in stage 1/3 (ConnectionError: the cluster went away); {kept} finished cells are kept" in err
    assert "Traceback (most recent call last)" in err and "the same command resumes" in err
    assert json.loads((tmp_path / "failed.json").read_text()) == {}
