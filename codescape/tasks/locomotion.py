"""Locomotion co-design tasks (paper section "Locomotion"; ``docs/physics-locomotion.md``).

A mass-spring robot travels as far to the right as it can in ``T`` steps. The
design vector is, in this order (so designs can be exchanged with other tools)::

    [l0 of every spring, k of every spring,
     A of every actuator, omega of every actuator, phi of every actuator]

springs and actuators in creation order. Morphology = ``l0`` and ``k``; control
= ``A``, ``omega``, ``phi``. Bounds: ``l0`` nominal x [0.8, 1.2], ``k`` nominal
x [0.4, 1.6], ``A`` in [-0.45, 0.45], ``omega`` in [-2, 2] rad/s, ``phi`` in
[-pi, pi] rad.

Loss = ``-x`` of the reference mass (node 0) in the last position ``x_{T-1}``:
the negative of the paper's quality, Eq. (1).

Documented behaviours of the jitted losses (they never raise):

* coordinates outside ``[-1, 1]`` are clipped to the box before simulation
  (the physics is undefined outside it: stiffness could turn negative); the
  clip passes the one-sided derivative from inside the box at exactly +-1
  (:func:`~codescape.tasks.space.clip_to_box`);
* a design with a NaN or inf coordinate, or one that diverges (a spring
  longer than ``divergence_ratio`` x its nominal length at any step), gets the
  finite loss ``diverged_loss`` (default 10.0, worse than any robot that walks)
  with an exactly zero gradient.

Use ``task.space.check(x)`` to reject such input eagerly instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..physics import mass_spring as ms
from .base import Task, TaskInfo
from .registry import register
from .space import DesignSpace, clip_to_box

__all__ = [
    "LocomotionConfig",
    "LocomotionTask",
    "LocomotionRollout",
    "lattice_robot",
    "locomotion_design_space",
    "ROBOT_CELLS",
]

#: Cells (i, j, actuated) of the paper's two robots, in creation order.
ROBOT_CELLS = {
    "locomotion_84": [(2, 0, 0), (0, 0, 0), (0, 1, 1), (0, 2, 0), (1, 2, 0), (2, 1, 1), (2, 2, 0)],
    "locomotion_155": [
        (2, 0, 1), (0, 0, 1), (0, 1, 1), (0, 2, 0), (1, 2, 0), (2, 1, 1),
        (2, 2, 0), (2, 3, 0), (2, 4, 0), (3, 1, 0), (4, 0, 1), (4, 1, 1),
    ],
}


def lattice_robot(cells, stiffness: float = 3e4, spacing: float = 0.05, offset=(0.1, 0.1)) -> ms.Model:
    """Build a lattice robot exactly as DiffTaichi's ``add_mesh_square``.

    Node ``(i, j)`` sits at ``offset + spacing * (i, j)``. Cell ``(i, j)`` has
    corners a=(i,j), b=(i,j+1), c=(i+1,j), d=(i+1,j+1), created in that order,
    and springs a-b, c-d (verticals), a-c, a-d, b-c, b-d; existing nodes and
    springs are reused. An actuated cell makes its verticals actuators unless the
    edge already existed. Nodes and springs are numbered by first creation.

    Args:
      cells: sequence of ``(i, j, actuated)``.
    """
    nodes: dict[tuple[int, int], int] = {}
    points = []
    springs = []
    seen: set[frozenset] = set()

    def node(ij):
        if ij not in nodes:
            nodes[ij] = len(points)
            points.append((offset[0] + spacing * ij[0], offset[1] + spacing * ij[1]))
        return nodes[ij]

    def spring(p, q, act):
        key = frozenset((p, q))
        if key in seen:
            return
        seen.add(key)
        springs.append((p, q, None, stiffness, bool(act)))

    for cell in cells:
        i, j, act = int(cell[0]), int(cell[1]), bool(cell[2])
        a, b, c, d = node((i, j)), node((i, j + 1)), node((i + 1, j)), node((i + 1, j + 1))
        spring(a, b, act)
        spring(c, d, act)
        for p, q in ((a, c), (a, d), (b, c), (b, d)):
            spring(p, q, False)
    return ms.Model.from_lists(points, springs)


def locomotion_design_space(robot: ms.Model) -> DesignSpace:
    """The paper's design space for a mass-spring robot (layout in the module docstring)."""
    S, na = robot.n_springs, robot.n_actuators
    l0, k = robot.rest_length, robot.stiffness
    lower = np.concatenate([0.8 * l0, 0.4 * k, np.full(na, -0.45), np.full(na, -2.0), np.full(na, -math.pi)])
    upper = np.concatenate([1.2 * l0, 1.6 * k, np.full(na, 0.45), np.full(na, 2.0), np.full(na, math.pi)])
    morph = np.concatenate([np.ones(2 * S, bool), np.zeros(3 * na, bool)])
    act = robot.actuator_springs
    names = (
        [f"l0[{i}]" for i in range(S)]
        + [f"k[{i}]" for i in range(S)]
        + [f"A[{j}:s{act[j]}]" for j in range(na)]
        + [f"omega[{j}:s{act[j]}]" for j in range(na)]
        + [f"phi[{j}:s{act[j]}]" for j in range(na)]
    )
    return DesignSpace(lower, upper, morph, names)


#: The paper's population and region samples per robot (section "Benchmarks",
#: "Sampling Gradients Across Regions").
ROBOT_INFO = {
    "locomotion_84": TaskInfo(population=250, region_samples=100, description="4 actuators, 72 + 12 dims",
                              small={"steps": 100}),
    "locomotion_155": TaskInfo(population=500, region_samples=200, description="11 actuators, 122 + 33 dims",
                               small={"steps": 100}),
}


@dataclass(frozen=True)
class LocomotionConfig:
    """Configuration of a locomotion task; defaults are the paper's.

    Attributes:
      steps: number of positions ``T`` (``T - 1`` transitions).
      checkpoint_every: steps per ``jax.checkpoint`` chunk in reverse mode.
      diverged_loss: the finite loss of a failed design.
      batch_multiple: per-device batch granularity of the batched paths.
      physics: the engine's :class:`~codescape.physics.mass_spring.Config`
        (``dt``, ``damping``, ``gravity``, ``ground``, ``contact``,
        ``divergence_ratio``, ``fast_sin``).
    """

    steps: int = 2048
    checkpoint_every: int = 2
    diverged_loss: float = 10.0
    batch_multiple: int = 8
    physics: ms.Config = field(default_factory=ms.Config)

    def __post_init__(self):
        if self.steps < 2:
            raise ValueError(f"steps must be >= 2, got {self.steps}")
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")

    def refined(self, factor: int) -> dict:
        """The overrides that simulate the same robot over the same span of time with a
        ``factor`` times smaller time step: ``dt / factor``, ``(steps - 1) factor + 1``
        positions and ``damping ** (1 / factor)`` per step (the same damping per second)."""
        return {"steps": (self.steps - 1) * factor + 1, "dt": self.physics.dt / factor,
                "damping": self.physics.damping ** (1.0 / factor)}


@dataclass(frozen=True)
class LocomotionRollout:
    """A simulated trajectory of one design, with what it takes to draw it.

    Attributes:
      name: the task's name.
      positions: ``(F, N, 2)`` node positions of ``F`` frames (the first is t = 0).
      times: ``(F,)`` time of each frame (s).
      springs: ``(S, 2)`` node indices of each spring (creation order).
      actuated: ``(S,)`` bool, the actuators.
      rest_length: ``(S,)`` the design's rest lengths (creation order).
      ground: height of the ground line.
      diverged: whether the design failed.
      loss: its loss.
    """

    name: str
    positions: np.ndarray
    times: np.ndarray
    springs: np.ndarray
    actuated: np.ndarray
    rest_length: np.ndarray
    ground: float
    diverged: bool
    loss: float


class LocomotionTask(Task):
    """A mass-spring locomotion task; see the module docstring."""

    def __init__(self, robot: ms.Model, config: LocomotionConfig | None = None, name: str = "locomotion",
                 info: TaskInfo | None = None):
        self.robot = robot
        # Simulate with actuators numbered first (identical physics, no gather).
        model, perm = robot.actuators_first_order()
        self.model = model  # the engine's model: actuators numbered first
        self._perm = perm.astype(np.int32)  # int32 indices work with and without x64
        self.config = config or LocomotionConfig()
        self.space = locomotion_design_space(robot)
        self.name = name
        self.info = info or TaskInfo(population=500, small={"steps": 100})
        self.worst_loss = float(self.config.diverged_loss)
        self.batch_multiple = int(self.config.batch_multiple)

    def to_params(self, X) -> tuple[ms.Params, jax.Array]:
        """Engine parameters, batch trailing, from designs ``X`` of shape ``(B, dim)``.

        Returns ``(params, bad)`` where ``bad`` flags rows with non-finite entries
        (they are replaced by the box centre); all rows are clipped to the box.
        """
        bad = ~jnp.all(jnp.isfinite(X), axis=1)
        X = jnp.where(bad[:, None], 0.0, clip_to_box(X))
        P = self.space.to_physical(X).T  # (dim, B)
        S, na = self.robot.n_springs, self.robot.n_actuators
        parts = jnp.split(P, np.cumsum([S, S, na, na])[:4].tolist(), axis=0)
        parts[0], parts[1] = parts[0][self._perm], parts[1][self._perm]
        # Materialise the physical design once: without the barrier XLA fuses
        # the clip-and-transpose into every simulation step.
        parts, bad = jax.lax.optimization_barrier((parts, bad))
        return ms.Params(*parts), bad

    def _loss(self, final: ms.State, bad, dtype):
        """Eq. (1), negated: ``-x`` of the reference mass at ``T``; failed designs get ``worst_loss``."""
        failed = bad | final.diverged
        return jnp.where(failed, jnp.asarray(self.worst_loss, dtype), -final.x[0, 0])

    def _batch_loss(self, X):
        params, bad = self.to_params(X)
        cfg = self.config
        final = ms.simulate(self.model, cfg.physics, params, cfg.steps - 1, checkpoint_every=cfg.checkpoint_every)
        return self._loss(final, bad, X.dtype)

    def state_trajectory(self, x, every: int):
        params, _ = self.to_params(x[None])
        traj, times, _ = ms.trajectory(self.model, self.config.physics, params, self.config.steps - 1, every)
        return times, traj.x.reshape(traj.x.shape[0], -1)  # node positions

    def rollout(self, x, frames: int | None = None) -> LocomotionRollout:
        x = self._check_design(x)
        n = self.config.steps - 1
        every = 1 if not frames else max(1, n // max(int(frames), 1))

        def build():
            def fn(x):
                params, bad = self.to_params(x[None])
                traj, times, final = ms.trajectory(self.model, self.config.physics, params, n, every)
                return traj.x[..., 0], times, params.l0[:, 0], self._loss(final, bad, x.dtype)[0], (bad | final.diverged)[0]

            return jax.jit(fn)

        xs, times, l0, loss, failed = self._cached(("rollout", every), build)(x)
        inv = np.empty_like(self._perm)
        inv[self._perm] = np.arange(len(self._perm))
        r = self.robot
        return LocomotionRollout(
            name=self.name, positions=np.asarray(xs), times=np.asarray(times) * self.config.physics.dt,
            springs=np.stack([r.a, r.b], axis=1), actuated=np.asarray(r.actuated), rest_length=np.asarray(l0)[inv],
            ground=float(self.config.physics.ground), diverged=bool(failed), loss=float(loss),
        )


def _factory(name):
    def make_task(cfg: LocomotionConfig) -> LocomotionTask:
        return LocomotionTask(lattice_robot(ROBOT_CELLS[name]), cfg, name=name, info=ROBOT_INFO[name])

    return make_task


for _name in ROBOT_CELLS:
    register(_name, _factory(_name), LocomotionConfig)
