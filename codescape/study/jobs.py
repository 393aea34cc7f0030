"""The study's built-in kinds of cell (:mod:`.cells`): what an ``optimize``, ``init``, ``landscape``,
``render``, ``timestep`` and ``stability`` cell computes into its directory, and the tasks they share."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from .. import io as cio
from .cells import Cell, register_kind

__all__ = ["task_of", "make_task", "result_of", "init_designs"]


def task_of(cell: Cell):
    """The cell's task, one object per configuration in this process, so its
    compiled programs are shared by every cell that uses it."""
    return make_task(cell.task, cell.task_config)


def make_task(name: str, config: dict):
    """Task ``name`` with the overrides ``config``, one object per configuration in this process."""
    return _make_task(name, json.dumps(dict(config), sort_keys=True))


@functools.lru_cache(maxsize=None)
def _make_task(name: str, config: str):
    from .. import tasks

    return tasks.make(name, **json.loads(config))


def _optimize(cell: Cell, d: Path, root: Path) -> dict:
    from ..optim import optimize

    task = task_of(cell)
    kept: dict[int, tuple] = {}
    explored = d / "explored.npz"
    if cell.keep and explored.exists():
        z = cio.load_npz(explored)
        for it in np.unique(z["iteration"]):
            m = z["iteration"] == it
            kept[int(it)] = (z["X"][m], z["loss"][m])

    def keep(row, X, L):
        it = int(row["iteration"])
        rng = np.random.default_rng([cell.seed, it])
        j = rng.choice(len(X), size=min(cell.keep, len(X)), replace=False)
        kept[it] = (np.asarray(X)[j], np.asarray(L)[j])
        if it % 5 == 0:
            _save_explored(explored, kept)

    res = optimize(task, cell.algo, budget=cell.budget, seed=cell.seed, population=cell.population,
                   restarts=cell.restarts, out=d, resume=True, callback=keep if cell.keep else None,
                   confirm_points=cell.confirm_points, compiled_loop=False, progress=False, **cell.hparams)
    if cell.keep:
        _save_explored(explored, kept)
    return result_of(res)


def result_of(res) -> dict:
    """What a finished optimisation cell records of its :class:`~codescape.optim.Result`."""
    h = res.history
    curve = [(int(r["evaluations"]), float(r["confirmed_best_loss"])) for r in h if np.isfinite(r["confirmed_best_loss"])]
    return {
        "best_loss": float(res.best_loss),
        "found_loss": float(res.found_loss),
        "found_best_loss": float(res.found_best_loss),
        "evaluations": int(res.evaluations),
        "curve": curve,
        "restarts": int(max((r["restart"] for r in h), default=0)),
        "search_seconds": float(h[-1]["wall_time"]) if h else 0.0,
        "confirm_seconds": float(res.confirm_seconds),
        "frozen_region_iterations": res.frozen_region_iterations[0],
        "region_iterations": res.frozen_region_iterations[1],
        "refused_moves": res.refused_moves,
        "stability": res.stability,
    }


def _save_explored(path: Path, kept: dict):
    its = sorted(kept)
    if not its:
        return
    cio.save_npz(path, X=np.concatenate([kept[i][0] for i in its]), loss=np.concatenate([kept[i][1] for i in its]),
                 iteration=np.concatenate([np.full(len(kept[i][1]), i) for i in its]))


def init_designs(seed: int, n: int, dim: int) -> np.ndarray:
    """``n`` designs from the distribution every algorithm starts from, uniform in ``[-0.5, 0.5]^dim``."""
    import jax

    return np.asarray(jax.random.uniform(jax.random.PRNGKey(seed), (n, dim), minval=-0.5, maxval=0.5))


def _finite_mean(L) -> float:
    finite = np.asarray(L)[np.isfinite(L)]
    return float(finite.mean()) if finite.size else float("nan")


def _init(cell: Cell, d: Path, root: Path) -> dict:
    task = task_of(cell)
    X = init_designs(cell.seed, int(cell.extra["designs"]), task.dim)
    L = task.confirm(X)
    cio.save_npz(d / "init.npz", X=X, loss=L)
    return {"L_init": _finite_mean(L), "losses": L.tolist(),
            "nominal_loss": float(task.confirm(np.zeros((1, task.dim)))[0])}


def _landscape(cell: Cell, d: Path, root: Path) -> dict:
    from ..analysis import sample_regions

    task = task_of(cell)
    rs = sample_regions(task, n_regions=int(cell.extra["regions"]), n_samples=int(cell.extra["samples"]),
                        seed=cell.seed, out=d, population=cell.population,
                        pfo_hparams={"particles": int(cell.extra["particles"]), "sigma": float(cell.extra["sigma"])},
                        compiled_loop=False)
    return {"regions": len(rs.rows)}


def _render(cell: Cell, d: Path, root: Path) -> dict:
    from ..render import render

    task = task_of(cell)
    z = cio.load_npz(Path(root) / cell.extra["design"])
    x = np.asarray(z["x"], np.float64)
    frames = int(cell.extra.get("frames", 120))
    gif = render(task, x, d / "best.gif", frames=frames)
    png = render(task, x, d / "best.png", frames=frames)
    return {"gif": str(gif.relative_to(d)), "png": str(png.relative_to(d)), "loss": float(task.confirm(x[None])[0]),
            "source": cell.extra["design"]}


def _timestep(cell: Cell, d: Path, root: Path) -> dict:
    """One design (``extra["design"]``) at each factor, or with ``extra["init"]`` the mean
    loss (``L_init``) of the :func:`_init` cell's designs at each factor."""
    from .. import tasks

    init, task = "init" in cell.extra, task_of(cell)
    if init:
        X = init_designs(cell.seed, int(cell.extra["init"]), task.dim)
    else:
        X = np.asarray(cio.load_npz(Path(root) / cell.extra["design"])["x"], np.float64)[None]
    losses = {}
    for f in [1, *cell.extra["factors"]]:
        # factor 1 is the cell's own task, whose confirmation program the study has compiled already
        fine = task if f == 1 else make_task(cell.task, tasks.refined(cell.task, int(f), **cell.task_config))
        L = fine.confirm(X)
        losses[str(int(f))] = _finite_mean(L) if init else float(L[0])
    return {"losses": losses, "source": cell.extra.get("design", "init")}


def _stability(cell: Cell, d: Path, root: Path) -> dict:
    """One design's float64 loss with the spread of ``extra["k"]`` copies moved by ``extra["eps"]``."""
    from ..tasks import stability

    x = np.asarray(cio.load_npz(Path(root) / cell.extra["design"])["x"], np.float64)
    if not np.all(np.isfinite(x)):  # a run that never found a finite loss: nothing to move
        return {"source": cell.extra["design"], "loss": float("inf"), "median": float("inf"), "low": float("inf"),
                "high": float("inf"), "diverged": True, "losses": [], "eps": float(cell.extra["eps"]),
                "k": int(cell.extra["k"]), "seed": int(cell.seed)}
    st = stability(task_of(cell), x[None], k=int(cell.extra["k"]), eps=float(cell.extra["eps"]), seed=cell.seed)
    return {"source": cell.extra["design"], **st.row(), "losses": st.losses[0].tolist()}


for _name, _run in (("optimize", _optimize), ("init", _init), ("landscape", _landscape), ("render", _render),
                    ("timestep", _timestep), ("stability", _stability)):
    register_kind(_name, _run)
