"""The study on a real local Ray cluster: the same results as in-process,
failing cells retried then recorded, a killed worker's cell rerun elsewhere, and a
killed driver's study resumed without redoing finished cells."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import threading
import time

import pytest

ray = pytest.importorskip("ray")
psutil = pytest.importorskip("psutil")

from codescape.study import plan as pl  # noqa: E402
from codescape.study import reproduce, run_study, scale  # noqa: E402
from codescape.study.cells import cell_dir  # noqa: E402
from codescape.study.ray_executor import RayExecutor  # noqa: E402

pytestmark = pytest.mark.xdist_group("ray")

# no exploration designs kept (smoke keeps them on Locomotion_84): a run that keeps them is never packed
TINY = dataclasses.replace(scale("smoke"), name="tiny", seeds=(0,), learning_rates=(0.1,), evo_sigmas=(0.3,),
                           exploration_keep=0)
ONLY = ["locomotion_84", "benchmark"]


def _numbers(cells: dict) -> dict:
    """Every cell's result without its timings, as JSON stores it."""
    return {k: json.loads(json.dumps({n: v for n, v in rec["result"].items() if not n.endswith("seconds")}))
            for k, rec in cells.items()}


@pytest.fixture(scope="module")
def cluster():
    """A real Ray head on this machine (two worker CPUs), shut down after the module."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("inproc")
    return _numbers(run_study(TINY, out, only=ONLY, progress=False)["cells"])


def test_ray_study_equals_in_process_cell_for_cell(cluster, reference, tmp_path):
    ex = RayExecutor(storage="shared")
    r = run_study(TINY, tmp_path, only=ONLY, executor=ex, progress=False)
    assert not r["failed"] and ex.slots == 2  # two CPUs, one per cell: two cells at once (the ETA's divisor)
    assert _numbers(r["cells"]) == reference
    for k in reference:  # every file the run directory holds is in the study directory
        d = tmp_path / "cells" / k
        assert (d / "cell.json").exists()
        if "/timestep/" not in k:  # a time-step check writes only its record
            assert (d / "history.csv").exists() or (d / "init.npz").exists(), k


def test_a_whole_study_on_ray_without_shared_storage(cluster, reference, tmp_path):
    """Every stage (benchmark, landscape, efficiency, the renders and time-step checks that
    read another cell's best design) on workers that share nothing with the driver (``stream`` storage)."""
    only = ["locomotion_84", "benchmark", "efficiency", "landscape", "designs"]
    r = reproduce(TINY, tmp_path, only=only, executor=RayExecutor(storage="stream"), progress=False)
    assert not r["failed"] and json.loads((tmp_path / "failed.json").read_text()) == {}
    got = _numbers(r["cells"])
    assert {k: got[k] for k in reference} == reference  # the benchmark, cell for cell as in-process
    kinds = {rec["spec"]["kind"] for rec in r["cells"].values()}
    assert kinds == {"optimize", "init", "landscape", "render", "timestep"}
    render = next(rec for rec in r["cells"].values() if rec["spec"]["kind"] == "render")
    assert (tmp_path / "cells" / render["id"] / render["result"]["gif"]).stat().st_size > 0
    page = (tmp_path / "report.html").read_text()
    for section in ("Benchmark", "Sample efficiency", "Landscape structure", "Best co-designs"):
        assert section in page
    assert re.search(r"Failed cells</h2>\s*<p>None\.</p>", page)


def test_packing_groups_seeds_and_one_numeric_hyperparameter():
    from codescape.study import packing

    sc = dataclasses.replace(TINY, seeds=(0, 1), learning_rates=(0.01, 0.1, 1.0))
    cells = pl.benchmark_cells(sc, "locomotion_84")
    packed = packing.pack(cells, max_runs=4)
    kinds = [(c.kind, c.algo) for c in packed]
    # sgd and adam: 3 learning rates x 2 seeds -> packs of 2 values x 2 seeds and 1 x 2
    assert kinds.count(("pack", "sgd")) == 2 and kinds.count(("pack", "adam")) == 2
    assert sum(len(packing.members(c)) if c.kind == "pack" else 1 for c in packed) == len(cells)
    ids = {m.id for c in packed if c.kind == "pack" for m in packing.members(c)} | {
        c.id for c in packed if c.kind != "pack"}
    assert ids == {c.id for c in cells}  # the members are exactly the cells they replace
    assert all(len(packing.members(c)) <= 4 for c in packed if c.kind == "pack")
    assert packing.pack(cells, max_runs=1) == cells


def test_a_packed_study_is_the_same_in_process_and_on_ray(cluster, tmp_path):
    sc = dataclasses.replace(TINY, name="tiny-pack", learning_rates=(0.01, 0.1))  # SGD and Adam pack 2 runs each
    a = run_study(sc, tmp_path / "a", only=ONLY, progress=False, pack=4)
    b = run_study(sc, tmp_path / "b", only=ONLY, executor=RayExecutor(), progress=False, pack=4)
    assert not a["failed"] and not b["failed"]
    assert _numbers(a["cells"]) == _numbers(b["cells"])
    packed = [rec for rec in a["cells"].values() if "packed_in" in rec]
    assert packed, "nothing was packed"


def test_a_raising_cell_is_retried_then_recorded_while_the_rest_finish(cluster, tmp_path):
    bad = dataclasses.replace(TINY, name="tiny-bad", particles=5)  # GC-PFO and PFO cells raise
    ex = RayExecutor(retries=2, backoff=0.05)
    r = run_study(bad, tmp_path, only=ONLY, executor=ex, progress=False)
    assert {v["spec"]["algo"] for v in r["failed"].values()} == {"gc-pfo", "pfo", *pl.VARIANTS}
    assert all(v["attempts"] == 3 and "multiple of particles" in v["error"] for v in r["failed"].values())
    tb = next(iter(r["failed"].values()))["traceback"]
    assert 'File "' in tb and "in validate" in tb and "\x1b[" not in tb  # the remote traceback, plain
    assert {rec["spec"]["algo"] for rec in r["cells"].values() if rec["spec"]["kind"] == "optimize"} == {
        "sgd", "adam", "cma-es", "ga"}


def _kill_first_running_cell(flag: dict, stop: threading.Event):
    """SIGKILL the first worker of this test's cluster (a descendant of this process: another Ray
    on the machine, a user's study beside the tests, is never touched) that runs a cell."""
    me = psutil.Process()
    while not stop.is_set():
        for p in me.children(recursive=True):
            try:
                cmd = " ".join(p.cmdline())
            except psutil.Error:  # gone meanwhile
                continue
            if "ray::_worker_entry" in cmd:
                p.send_signal(signal.SIGKILL)
                flag["killed"] = p.pid
                return
        time.sleep(0.02)


def test_a_killed_worker_s_cell_is_rerun_and_the_study_finishes_the_same(cluster, reference, tmp_path):
    flag, stop = {}, threading.Event()
    killer = threading.Thread(target=_kill_first_running_cell, args=(flag, stop))
    killer.start()
    try:
        r = run_study(TINY, tmp_path, only=ONLY, executor=RayExecutor(), progress=False)
    finally:
        stop.set()
        killer.join()
    assert flag.get("killed"), "no running cell was found to kill"
    assert not r["failed"]
    assert _numbers(r["cells"]) == reference


def test_a_killed_driver_s_study_resumes_without_redoing_finished_cells(cluster, reference, tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run_study(TINY, tmp_path, only=ONLY, executor=RayExecutor(max_in_flight=1), progress=False,
                  stop_after=3)
    parts, tasks = pl.parse_only(ONLY, TINY)
    done = [c for c in pl.stage1(TINY, parts, tasks) if (cell_dir(tmp_path, c) / "cell.json").exists()]
    assert len(done) == 3
    stamps = {c.id: (cell_dir(tmp_path, c) / "cell.json").stat().st_mtime_ns for c in done}
    r = run_study(TINY, tmp_path, only=ONLY, executor=RayExecutor(), progress=False)
    assert _numbers(r["cells"]) == reference
    for c in done:
        assert (cell_dir(tmp_path, c) / "cell.json").stat().st_mtime_ns == stamps[c.id]


@pytest.mark.parametrize("storage", ["stream", "shared"])
def test_ray_cells_start_only_after_the_cells_they_read_from(cluster, tmp_path, storage):
    """Readers first in the batch, their source last, as many in flight as the batch holds: each
    reader is submitted after its source has finished (checked at submission, not by timing)."""
    import test_schedule as ts

    ex = RayExecutor(storage=storage, retries=0)
    ts.check_readers_wait_for_their_source(ex, tmp_path / "ok")
    ts.check_readers_of_a_failed_cell_fail_unrun(ex, tmp_path / "bad")
    ts.check_a_reader_without_its_source_is_a_planning_error(ex, tmp_path / "plan")
