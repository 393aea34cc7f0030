"""The study's three scales: what each part runs, and how big.

A :class:`Scale` is plain data: the study (:mod:`codescape.study.plan`) reads
every size from it, so ``smoke`` (the test suite's), ``laptop`` and ``paper``
run the same code. The paper's values are in ``PAPER``; ``laptop`` was sized
from costs measured on a 2-core machine (``docs/results/``, README).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Scale", "SCALES", "PARTS", "TASKS", "scale", "from_record"]

TASKS = ("locomotion_84", "locomotion_155", "manipulation_216", "manipulation_320")

#: the study's parts, in the order they run (``--only`` takes these names and task names)
PARTS = ("benchmark", "efficiency", "exploration", "ablation", "landscape", "readings", "designs", "stability",
         "held-out", "convergence")


def in_order(parts) -> list[str]:
    """The names among ``parts`` in the order of :data:`PARTS` (each layer's table of parts is walked so)."""
    return [p for p in PARTS if p in set(parts)]


def sections(table: dict, parts) -> list:
    """The sections a layer's per-part table (``part -> tuple of sections``) lists for ``parts``, in
    the order of :data:`PARTS`, each once however many parts share it."""
    return list(dict.fromkeys(s for p in in_order(parts) for s in table[p]))

#: GC-PFO readings the study compares (``readings`` part): (cov_from, loss_scaling, grad_norm)
READINGS = tuple(
    (c, s, g) for c in ("resampled", "evaluated") for s in ("raw", "standardize") for g in ("raw", "unit")
)


@dataclass(frozen=True)
class Scale:
    """Every size of the study.

    Attributes:
      name: ``smoke``, ``laptop`` or ``paper`` (or your own).
      tasks: task name -> configuration overrides (horizon, environments).
      budget: task name -> ``B``, evaluations per benchmark run.
      population: task name -> candidates per iteration of GC-PFO, PFO, SGD and
        Adam (None: the task's default, the paper's 250 / 500).
      particles: GC-PFO / PFO particles per region (paper: 50).
      sigma: GC-PFO / PFO step size (paper: 0.2).
      seeds: seeds of every benchmark, ablation and readings cell.
      learning_rates: SGD and Adam grid (paper: 10 values log-spaced over 3 decades).
      evo_sigmas: CMA-ES and GA step sizes.
      evo_populations: task name -> the two population sizes of CMA-ES and GA.
      grid_extensions: how many values beyond each end of a baseline's grid the
        study adds when the selected value sits on an edge, one at a time with
        the grid's spacing (:func:`~codescape.study.plan.extensions`).
      efficiency_factor: ``M``: baselines run up to ``M x B`` evaluations.
      efficiency_seeds: seeds of the sample-efficiency runs.
      efficiency_tasks: the tasks sample efficiency is measured on (None: every
        task of the study; the paper measures it on Locomotion_155).
      exploration_task, exploration_keep: t-SNE task; designs kept per iteration
        of each run (a deterministic subsample).
      ablation_task, ablation_budget: the ablation's task and ``B`` (None: its
        benchmark budget).
      landscape_regions: regions per task (paper: 1,000).
      landscape_samples: task -> samples per region (None: the task's, paper's).
      readings_tasks: tasks of the readings part.
      readings_seeds: seeds of the readings part (None: ``seeds``).
      init_designs: designs drawn from the common initial distribution to
        estimate ``L_init`` (their mean float64 loss).
      render_frames: frames of each best design's GIF.
      timestep_factors: the time-step check (codescape, not the paper's): each
        algorithm's best design per seed at its selected setting re-evaluated in
        float64 with a ``factor`` times smaller time step over the same span of time
        (:func:`codescape.tasks.refined`); empty: no check.
      timestep_further: further factors of the time-step check, in a cell of their own per design
        beside its check (so that the check's cells, and what counts as a design whose loss holds,
        its loss at ``timestep_factors[-1]``, stay as they are); empty: none.
      timestep_tasks: the tasks of the time-step check (None: every task of the scale with a
        refinement, :func:`codescape.tasks.refinable`).
      slice_grid: points per side of the landscape slices.
      stability_k, stability_eps: the ``stability`` part (codescape, not the paper's): every
        best design the report shows (the benchmark's selected settings, the ablation, the
        readings, the bounds) and ``stability_k`` copies moved by ``stability_eps`` (box units)
        along seeded random directions, each evaluated alone in float64
        (:func:`codescape.tasks.stability`): the loss with its spread.
      held_out_seeds: the ``held-out`` part (codescape, not the paper's): every algorithm of the
        study at its selected setting on these seeds, which no selection sees (they must not
        overlap ``seeds``), with the stability spread and the time-step check of each best design.
      convergence_factors, convergence_seeds, convergence_budget: the ``convergence`` part
        (codescape, not the paper's; :mod:`~.convergence`): every algorithm of the study at its
        selected setting searching at ``dt / k`` for each ``k`` of ``convergence_factors``, on
        ``convergence_seeds`` (None: ``seeds``) with ``convergence_budget`` (task -> B; None: the
        benchmark's), on the tasks of the time-step check; at ``k = 1`` these are the benchmark's
        own runs.
      algorithms: algorithms added to the study beside the paper's and codescape's
        (``codescape reproduce --algorithm NAME``; names or ``module.path:ClassName``),
        each run through every part that takes a benchmark algorithm at its selected setting.
    """

    name: str
    tasks: dict
    budget: dict
    population: dict = field(default_factory=dict)
    particles: int = 50
    sigma: float = 0.2
    seeds: tuple = (0, 1, 2, 3, 4)
    learning_rates: tuple = tuple(float(v) for v in np.geomspace(1e-3, 1.0, 10))
    evo_sigmas: tuple = (0.1, 0.2, 0.4, 0.8)
    evo_populations: dict = field(default_factory=dict)
    grid_extensions: int = 3
    efficiency_factor: int = 1000
    efficiency_seeds: tuple = (0, 1, 2, 3, 4)
    efficiency_tasks: tuple | None = None
    exploration_task: str = "locomotion_155"
    exploration_keep: int = 8
    ablation_task: str = "locomotion_155"
    ablation_budget: int | None = None
    landscape_regions: int = 1000
    landscape_samples: dict = field(default_factory=dict)
    readings_tasks: tuple = ("locomotion_84",)
    readings_seeds: tuple | None = None
    init_designs: int = 32
    render_frames: int = 120
    slice_grid: int = 25
    timestep_factors: tuple = (2, 4)
    timestep_further: tuple = (8,)
    timestep_tasks: tuple | None = None
    algorithms: tuple = ()
    stability_k: int = 16
    stability_eps: float = 1e-12
    held_out_seeds: tuple = (100, 101, 102, 103, 104)
    convergence_factors: tuple = (1, 2, 4)
    convergence_seeds: tuple | None = None
    convergence_budget: dict | None = None

    def __post_init__(self):
        both = sorted(set(self.seeds) & set(self.held_out_seeds))
        if both:
            raise ValueError(f"scale {self.name}: held_out_seeds {tuple(self.held_out_seeds)} overlap the seeds the "
                             f"selection sees {tuple(self.seeds)} (both hold {both})")
        if set(self.timestep_further) & set(self.timestep_factors):
            raise ValueError(f"scale {self.name}: timestep_further {tuple(self.timestep_further)} repeats factors of "
                             f"timestep_factors {tuple(self.timestep_factors)}")
        if self.timestep_tasks is not None:
            from .. import tasks as tk

            can = [t for t in self.tasks if t in tk.refinable()]
            bad = [t for t in self.timestep_tasks if t not in can]
            if bad:
                raise ValueError(f"scale {self.name}: timestep_tasks {bad} are not tasks of the scale with a "
                                 f"refinement; choose from {', '.join(can)}")

    def timestep_checked(self) -> list[str]:
        """The tasks of the time-step check: ``timestep_tasks`` (None: every task of the scale with a
        refinement), none without ``timestep_factors``."""
        from .. import tasks as tk

        if not self.timestep_factors:
            return []
        return [t for t in self.tasks if t in tk.refinable()
                and (self.timestep_tasks is None or t in self.timestep_tasks)]

    def record(self) -> dict:
        return dataclasses.asdict(self)


def _per_task(v):
    return {t: v for t in TASKS}


PAPER = Scale(
    name="paper",
    tasks={t: {} for t in TASKS},
    budget=_per_task(50_000),
    evo_populations={"locomotion_84": (50, 250), **{t: (50, 500) for t in TASKS[1:]}},
    efficiency_factor=1000,
    landscape_regions=1000,
)

LAPTOP = Scale(
    name="laptop",
    tasks={
        "locomotion_84": {},
        "locomotion_155": {"steps": 1024},
        "manipulation_216": {"steps": 300, "n_envs": 2},
        "manipulation_320": {"steps": 300, "n_envs": 2},
    },
    budget={"locomotion_84": 5_000, "locomotion_155": 5_000, "manipulation_216": 1_000, "manipulation_320": 1_000},
    population={"locomotion_84": 250, "locomotion_155": 250, "manipulation_216": 100, "manipulation_320": 100},
    seeds=(0, 1, 2),
    learning_rates=tuple(float(v) for v in np.geomspace(1e-3, 1.0, 4)),
    evo_sigmas=(0.1, 0.2, 0.4, 0.8),
    evo_populations={"locomotion_84": (50, 250), "locomotion_155": (50, 250),
                     "manipulation_216": (50, 100), "manipulation_320": (50, 100)},
    efficiency_factor=10,
    efficiency_seeds=(0,),
    exploration_keep=8,
    ablation_budget=10_000,  # 40 iterations: w/o P3 restricts steps from iteration 20 on (paper)
    landscape_regions=40,
    landscape_samples={"locomotion_84": 100, "locomotion_155": 100, "manipulation_216": 50, "manipulation_320": 50},
    init_designs=16,
    render_frames=60,
)

# one task of each kind (most of the smoke study's time is compiling each task's programs), at the
# tasks' own small configurations (TaskInfo.small), which the registry and golden tests use too;
# every part runs on them: the exploration and the ablation on Locomotion_84
_SMOKE_TASKS = {"locomotion_84": {"steps": 100}, "manipulation_216": {"steps": 60, "n_envs": 2}}

SMOKE = Scale(
    name="smoke",
    tasks=_SMOKE_TASKS,
    budget={t: 48 for t in _SMOKE_TASKS},
    population={t: 16 for t in _SMOKE_TASKS},
    particles=8,
    seeds=(0,),
    learning_rates=(0.01, 0.1),
    evo_sigmas=(0.2, 0.4),
    evo_populations={t: (16,) for t in _SMOKE_TASKS},  # one batch shape for every algorithm: one compilation per task
    grid_extensions=1,
    efficiency_factor=2,
    efficiency_seeds=(0,),
    exploration_task="locomotion_84",
    exploration_keep=4,
    ablation_task="locomotion_84",
    landscape_regions=3,
    landscape_samples={t: 16 for t in _SMOKE_TASKS},
    init_designs=4,
    render_frames=8,
    slice_grid=4,  # 16 points: the same batch shape as the populations
    timestep_factors=(2,),
    timestep_further=(),  # a refined program more to compile; the laptop and paper stores measure it
    timestep_tasks=("locomotion_84",),  # the check's code on one task: a refined manipulation program costs a compile
    held_out_seeds=(100,),
    convergence_factors=(1,),  # the part's cells on the benchmark's own runs: no refined programs to compile
)

#: the paper's protocol at the paper's sizes on the two locomotion tasks (the study that runs on
#: one 2-core machine in about 14 hours, docs/study.md): B = 50,000 (the paper's exploration and
#: ablation budget; its benchmark budget is not stated), 5 seeds; the readings on 3 seeds;
#: sample efficiency on Locomotion_155 only (where the paper measures it), M = 10 and 3 seeds
#: (the paper's M = 1,000 is out of reach on a CPU)
PAPER_LOCOMOTION = dataclasses.replace(
    PAPER,
    name="paper-locomotion",
    tasks={"locomotion_84": {}, "locomotion_155": {}},
    budget={"locomotion_84": 50_000, "locomotion_155": 50_000},
    evo_populations={"locomotion_84": (50, 250), "locomotion_155": (50, 500)},
    efficiency_factor=10,
    efficiency_seeds=(0, 1, 2),
    efficiency_tasks=("locomotion_155",),
    readings_seeds=(0, 1, 2),
    exploration_keep=4,  # 400 designs per run for the t-SNE (the paper does not say); keeps its store small
)

#: the laptop study at each task's converged time step (codescape.tasks.CONVERGED: the same span
#: of time at dt / 4 on three tasks, at dt on Manipulation_320), with the laptop store's peers;
#: its time-step check runs finer again (dt / 8 and dt / 16 where the step is dt / 4), and the
#: convergence part, which measured that step, is not repeated
LAPTOP_CONVERGED = dataclasses.replace(
    LAPTOP,
    name="laptop-converged",
    tasks={t: {**c, "fidelity": "converged"} for t, c in LAPTOP.tasks.items()},
    algorithms=("guided-es", "sep-cma-es", "asebo"),
    convergence_factors=(),
)

SCALES = {s.name: s for s in (SMOKE, LAPTOP, LAPTOP_CONVERGED, PAPER, PAPER_LOCOMOTION)}


def scale(name_or_scale) -> Scale:
    """A scale by name (:data:`SCALES`: ``smoke``, ``laptop``, ``paper`` ...) or a Scale itself."""
    if isinstance(name_or_scale, Scale):
        return name_or_scale
    if name_or_scale not in SCALES:
        raise ValueError(f"unknown scale {name_or_scale!r}; choose one of {', '.join(SCALES)}")
    return SCALES[name_or_scale]


def from_record(record: dict) -> Scale:
    """The :class:`Scale` a study recorded (``study.json``'s ``scale``, as JSON stores it); a field
    the record lacks (it was written before the field existed) is the named scale's, else the
    default."""
    fields = {f.name for f in dataclasses.fields(Scale)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in record.items() if k in fields}
    kw["evo_populations"] = {t: tuple(v) for t, v in kw.get("evo_populations", {}).items()}
    named = SCALES.get(kw.get("name"))
    if named is not None:
        kw = {**{f: getattr(named, f) for f in fields if f not in kw}, **kw}
    return Scale(**kw)
