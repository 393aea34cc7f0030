"""Locomotion co-design tasks (paper section "Locomotion"; spec ``locomotion.md``).

A mass-spring robot travels as far to the right as it can in ``T`` steps. The
design vector is, in this order (so designs can be exchanged with other tools)::

    [l0 of every spring, k of every spring,
     A of every actuator, omega of every actuator, phi of every actuator]

springs and actuators in creation order. Morphology = ``l0`` and ``k``; control
= ``A``, ``omega``, ``phi``. Bounds: ``l0`` nominal x [0.8, 1.2], ``k`` nominal
x [0.4, 1.6], ``A`` in [-0.45, 0.45], ``omega`` in [-2, 2] rad/s, ``phi`` in
[-pi, pi] rad.

Loss = ``-x`` of the reference mass (node 0) in the last position ``x_{T-1}``.

Documented behaviours of the jitted losses (they never raise):

* coordinates outside ``[-1, 1]`` are clipped to the box before simulation
  (the physics is undefined outside it: stiffness could turn negative);
* a design with a NaN or inf coordinate, or one that diverges (a spring
  longer than ``divergence_ratio`` x its nominal length at any step), gets the
  finite loss ``diverged_loss`` (default 10.0, worse than any robot that walks)
  with an exactly zero gradient.

Use ``task.space.check(x)`` to reject such input eagerly instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import mass_spring as ms
from .base import Task, register, subconfig
from .space import DesignSpace

__all__ = [
    "LocomotionConfig",
    "LocomotionTask",
    "LocomotionRollout",
    "lattice_robot",
    "locomotion_design_space",
    "ROBOT_CELLS",
]

_SIM = ms.MassSpringConfig  # simulator defaults live there, once

#: Cells (i, j, actuated) of the paper's two robots, in creation order.
ROBOT_CELLS = {
    "locomotion_84": [(2, 0, 0), (0, 0, 0), (0, 1, 1), (0, 2, 0), (1, 2, 0), (2, 1, 1), (2, 2, 0)],
    "locomotion_155": [
        (2, 0, 1), (0, 0, 1), (0, 1, 1), (0, 2, 0), (1, 2, 0), (2, 1, 1),
        (2, 2, 0), (2, 3, 0), (2, 4, 0), (3, 1, 0), (4, 0, 1), (4, 1, 1),
    ],
}


def lattice_robot(cells, stiffness: float = 3e4, spacing: float = 0.05, offset=(0.1, 0.1)) -> ms.Robot:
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
    return ms.Robot.from_lists(points, springs)


def locomotion_design_space(robot: ms.Robot) -> DesignSpace:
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


@dataclass(frozen=True)
class LocomotionConfig:
    """Configuration of a locomotion task; defaults are the paper's.

    ``steps``, ``dt``, ``damping``, ``gravity``, ``ground``, ``contact``,
    ``divergence_ratio``, ``checkpoint_every`` and ``fast_sin`` go to
    :class:`~codescape.tasks.mass_spring.MassSpringConfig`; ``diverged_loss`` is
    the finite loss of a failed design; ``batch_multiple`` the per-device batch
    granularity of the batched paths.
    """

    steps: int = _SIM.steps
    dt: float = _SIM.dt
    damping: float = _SIM.damping
    gravity: float = _SIM.gravity
    ground: float = _SIM.ground
    contact: bool = _SIM.contact
    divergence_ratio: float = _SIM.divergence_ratio
    checkpoint_every: int = _SIM.checkpoint_every
    fast_sin: bool = _SIM.fast_sin
    diverged_loss: float = 10.0
    batch_multiple: int = 8

    def sim_config(self) -> ms.MassSpringConfig:
        return subconfig(self, ms.MassSpringConfig)


class LocomotionRollout(NamedTuple):
    """A simulated trajectory of one design.

    Attributes:
      positions: ``(T, N, 2)`` node positions.
      design: the physical :class:`~codescape.tasks.mass_spring.Design` (batch 1).
      diverged: whether the design failed.
      loss: its loss.
      dt: time step (s).
    """

    positions: np.ndarray
    design: ms.Design
    diverged: bool
    loss: float
    dt: float


class LocomotionTask(Task):
    """A mass-spring locomotion task; see the module docstring."""

    def __init__(self, robot: ms.Robot, config: LocomotionConfig | None = None, name: str = "locomotion"):
        self.robot = robot
        # Simulate with actuators numbered first (identical physics, no gather).
        self._sim_robot, self._perm = robot.actuators_first_order()
        self._perm = self._perm.astype(np.int32)  # int32 indices work with and without x64
        self.config = config or LocomotionConfig()
        self.sim = self.config.sim_config()
        self.space = locomotion_design_space(robot)
        self.name = name
        self.worst_loss = float(self.config.diverged_loss)
        self.batch_multiple = int(self.config.batch_multiple)

    def design(self, X) -> tuple[ms.Design, jax.Array]:
        """Physical design, batch trailing, from ``X`` of shape ``(B, dim)``.

        Returns ``(design, bad)`` where ``bad`` flags rows with non-finite entries
        (they are replaced by the box centre); all rows are clipped to the box.
        """
        bad = ~jnp.all(jnp.isfinite(X), axis=1)
        X = jnp.where(bad[:, None], 0.0, jnp.clip(X, -1.0, 1.0))
        P = self.space.to_physical(X).T  # (dim, B)
        S, na = self.robot.n_springs, self.robot.n_actuators
        parts = jnp.split(P, np.cumsum([S, S, na, na])[:4].tolist(), axis=0)
        parts[0], parts[1] = parts[0][self._perm], parts[1][self._perm]
        # Materialise the physical design once: without the barrier XLA fuses
        # the clip-and-transpose into every simulation step.
        parts, bad = jax.lax.optimization_barrier((parts, bad))
        return ms.Design(*parts), bad

    def _batch_loss(self, X):
        design, bad = self.design(X)
        final = ms.simulate(self._sim_robot, self.sim, design)
        failed = bad | final.diverged
        return jnp.where(failed, jnp.asarray(self.worst_loss, X.dtype), -final.x[0, 0])

    def rollout(self, x) -> LocomotionRollout:
        x = jnp.asarray(x)
        if x.shape != (self.dim,):
            raise ValueError(f"{self.name}: design must have shape ({self.dim},); got {x.shape}")
        if "_rollout_fn" not in self.__dict__:
            def fn(x):
                design, bad = self.design(x[None])
                xs, final = ms.rollout(self._sim_robot, self.sim, design)
                failed = bad | final.diverged
                loss = jnp.where(failed, self.worst_loss, -final.x[0, 0])
                return xs[..., 0], design, failed[0], loss[0]

            self._rollout_fn = jax.jit(fn)
        xs, design, failed, loss = self._rollout_fn(x)
        return LocomotionRollout(np.asarray(xs), design, bool(failed), float(loss), self.sim.dt)


def _factory(name):
    def make_task(cfg: LocomotionConfig) -> LocomotionTask:
        return LocomotionTask(lattice_robot(ROBOT_CELLS[name]), cfg, name=name)

    return make_task


for _name in ROBOT_CELLS:
    register(_name, _factory(_name), LocomotionConfig)
