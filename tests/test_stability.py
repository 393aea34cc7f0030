"""A loss with its spread: ``cs.stability`` on a smooth and on a chaotic design, what a
run records of its best, and the study's stability part and its readings on hand-made results."""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import io as cio
from codescape import tasks
from codescape.tasks.stability import EPS, TOLERANCE, directions

DATA = Path(__file__).parent / "data"


def test_a_smooth_design_holds_to_1e_9_and_a_chaotic_one_spreads():
    """Full-horizon Locomotion_84: the tests' sensitive gait (a good gait, smooth at this scale) and
    a chaotic gait from the paper-locomotion store (PFO seed 0), whose recorded float64 loss another
    machine gave as -0.617 for -0.704."""
    task = tasks.make("locomotion_84")
    X = np.stack([np.load(DATA / "gait_locomotion_84.npy"), np.load(DATA / "chaotic_locomotion_84.npy")])
    st = cs.stability(task, X)
    np.testing.assert_array_equal(st.loss, cs.confirm(task, X))  # the loss is confirm's, untouched
    assert st.k == 16 and st.eps == EPS and st.losses.shape == (2, 16)
    smooth, chaotic = st.row(0), st.row(1)
    assert abs(smooth["high"] - smooth["loss"]) <= 1e-9 and abs(smooth["low"] - smooth["loss"]) <= 1e-9
    assert abs(smooth["median"] - smooth["loss"]) <= 1e-9 and not smooth["diverged"]
    # it spreads at 1e-12 (by how much, and whether a copy diverges, is the machine's rounding: not asserted)
    assert chaotic["high"] - chaotic["low"] > 1e-2 and st.spread[1] > TOLERANCE
    again = cs.stability(task, X[1:])
    np.testing.assert_array_equal(again.losses[0], st.losses[1])  # seeded: the same copies every time


def test_non_finite_copies_count_as_the_worst_and_are_never_dropped():
    space = tasks.DesignSpace(-np.ones(3), np.ones(3), [True, False, False])
    # NaN beyond a hair's breadth from the origin: the design is fine, every copy is not
    t = tasks.custom(lambda x: jnp.where(jnp.sum(x ** 2) > 1e-30, jnp.nan, 0.0) + jnp.sum(x), space, name="cliff")
    st = cs.stability(t, np.zeros(3), k=4, eps=1e-3)
    assert st.loss[0] == 0.0 and st.diverged[0] and st.high[0] == np.inf and st.median[0] == np.inf
    assert np.all(np.isnan(st.losses[0]))
    with pytest.raises(ValueError, match="k must be >= 1 and eps > 0"):
        cs.stability(t, np.zeros(3), k=0)
    U = directions(0, 5, 7)
    np.testing.assert_allclose(np.linalg.norm(U, axis=1), 1.0)


def test_a_run_records_its_confirmed_best_with_its_spread(tmp_path):
    task = tasks.make("locomotion_84", steps=50)
    res = cs.optimize(task, "cma-es", budget=64, population=16, seed=0, out=tmp_path / "r")
    st = res.stability
    assert st["loss"] == res.best_loss and st["k"] == 16 and st["low"] <= st["median"] <= st["high"]
    z = cio.load_npz(tmp_path / "r" / "best.npz")
    assert float(z["stability_median"]) == st["median"] and bool(z["stability_diverged"]) == st["diverged"]
    assert cs.optimize(task, "cma-es", budget=64, population=16, seed=0, stability=0).stability is None
    from codescape.cli import main

    assert main(["evaluate", "--task", "locomotion_84", "--set", "steps=50", "--design", str(tmp_path / "r" / "best.npz")]) == 0


def test_the_best_design_whose_loss_holds_is_rendered_beside_the_best():
    import dataclasses

    from codescape.study import plan as pl
    from codescape.study import scale
    from codescape.study.results import CellResult

    t = "locomotion_84"
    sc = dataclasses.replace(scale("smoke"), tasks={t: {"steps": 50}}, seeds=(0, 1), timestep_factors=(2,))
    # (best loss, at dt / 2, spread) per seed: GC-PFO seed 0 is the best but the time step's (-1.0 -> -0.5);
    # CMA-ES seed 0 holds but spreads; CMA-ES seed 1 (-0.85) is the best that holds
    designs = {("gc-pfo", 0): (-1.0, -0.5, 0.0), ("gc-pfo", 1): (-0.8, -0.79, 0.0),
               ("cma-es", 0): (-0.9, -0.9, 1e-3), ("cma-es", 1): (-0.85, -0.84, 0.0)}
    finished = {}

    def finish(c, result):
        finished[c.id] = CellResult.of({"id": c.id, "spec": c.spec(), "result": result, "seconds": 0.0}, Path("cells") / c.id)

    for c in pl.benchmark_cells(sc, t):
        if (c.algo, c.seed) in designs and (c.algo == "gc-pfo" or c.hparams["sigma"] == sc.evo_sigmas[0]):
            finish(c, {"best_loss": designs[(c.algo, c.seed)][0]})
    sel = pl.selection(sc, [t], finished)
    parts = ("benchmark", "designs", "stability")
    by_design = {f"cells/{k}/best.npz": r for k, r in finished.items()}
    for c in pl.timestep_cells(sc, [t], sel):
        if "design" in c.extra:
            r = by_design[c.extra["design"]]
            finish(c, {"losses": {"1": r.best_loss, "2": designs[(r.algo, r.seed)][1]}})
    for c in pl.stability_cells(sc, parts, [t], sel):
        r = by_design[c.extra["design"]]
        L, _, spread = designs[(r.algo, r.seed)]
        finish(c, {"low": L, "high": L + spread, "median": L, "diverged": False})
    best = pl.best_designs(sc, [t], finished)
    holding = pl.holding_designs(sc, parts, [t], sel, finished)
    assert "/gc-pfo/" in best[t] and "seed0" in best[t]
    assert "/cma-es/" in holding[t] and "seed1" in holding[t]
    renders = pl.stage3(sc, parts, [t], best, holding)
    assert [c.extra["design"] for c in renders] == [best[t], holding[t]]
