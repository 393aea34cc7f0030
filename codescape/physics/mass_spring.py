"""Differentiable 2-D mass-spring engine (DiffTaichi's ``mass_spring.py`` physics).

The physics, step by step (``docs/physics-locomotion.md`` has the full account):

* spring force ``F = k (l - l0_t) d / l`` with ``d = x_a - x_b``,
  ``l = |d| + 1e-4``; ``-F`` acts on ``a`` and ``+F`` on ``b``;
* actuators: ``l0_t = l0 (1 + A sin(omega t + phi))`` with ``t`` in seconds;
* semi-implicit Euler: ``v <- gamma v + dt (g + F / m)``, then ``x <- x + dt v``;
* ground ``y = ground``: if the step would take a mass below the ground while its
  vertical velocity is below ``-1e-4``, it moves only until the time of impact
  ``toi = -(y - ground) / v_y`` and both velocity components become zero;
* step ``t`` uses actuation time ``t dt`` and maps ``x_t`` to ``x_{t+1}``.

The interface every engine in :mod:`codescape.physics` shares:

* :class:`Config`: static settings (Python values);
* :class:`Model`: the static topology (point masses and springs);
* :class:`Params`: what a design sets (rest lengths, stiffnesses, actuation),
  traced arrays;
* :class:`State`: positions, velocities and the ``diverged`` flag;
* ``init(model, batch) -> State``, ``step(model, cfg, params, state, t) -> State``,
  ``simulate`` (memory-bounded) and ``trajectory`` (frames), both over the shared
  loops of :mod:`codescape.physics.scan`.

Layout, chosen for speed on CPU and GPU alike: the batch of designs is the
*trailing* axis of every array (positions are ``(n_nodes, 2, B)``, spring
parameters ``(n_springs, B)``) and the spring-to-mass scatter is one
``segment_sum``.

Divergence: explicit springs can blow up. A design is flagged *diverged* at the
first step where any spring is longer than ``divergence_ratio`` times its
nominal length (or a length is not finite); from then on its state is frozen, so
values stay finite and the reverse pass through it is exactly zero. Tasks turn
the flag into a finite worst-case loss.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import scan

__all__ = ["Config", "Model", "Params", "State", "init", "step", "finalize", "simulate", "trajectory", "fast_sin"]


@dataclass(frozen=True)
class Config:
    """Static engine settings; the defaults are the paper's.

    Attributes:
      dt: time step (s).
      damping: velocity factor ``gamma`` applied every step.
      gravity: vertical acceleration (length units / s^2).
      ground: height of the ground line.
      contact: enable time-of-impact ground contact.
      divergence_ratio: a spring longer than this times its nominal length marks
        the design as diverged (random designs stay below 2.3x).
      fast_sin: in float32, use a range-reduced odd polynomial for ``sin`` (max
        abs error about 6e-8, below float32 resolution; XLA:CPU's ``sin`` is
        slow). Set False to use ``jnp.sin``. Float64 always uses ``jnp.sin``,
        so a float64 evaluation is the model to float64 precision.
    """

    dt: float = 0.004
    damping: float = 0.96
    gravity: float = -4.8
    ground: float = 0.1
    contact: bool = True
    divergence_ratio: float = 3.0
    fast_sin: bool = True

    def __post_init__(self):
        if self.dt <= 0:
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if not 0 < self.damping <= 1:
            raise ValueError(f"damping must lie in (0, 1], got {self.damping}")


@dataclass(frozen=True, eq=False)
class Model:
    """A robot's static topology: point masses and springs.

    Attributes:
      points: ``(N, 2)`` initial positions.
      a, b: ``(S,)`` spring endpoints (node indices).
      rest_length: ``(S,)`` nominal rest lengths.
      stiffness: ``(S,)`` nominal stiffnesses.
      actuated: ``(S,)`` boolean, True for actuators.
      mass: ``(N,)`` point masses (DiffTaichi: all 1).
    """

    points: np.ndarray
    a: np.ndarray
    b: np.ndarray
    rest_length: np.ndarray
    stiffness: np.ndarray
    actuated: np.ndarray
    mass: np.ndarray

    @staticmethod
    def from_lists(points, springs, mass=None) -> "Model":
        """Build from DiffTaichi-style lists.

        Args:
          points: list of ``(x, y)``.
          springs: list of ``(a, b, rest_length, stiffness, actuated)``; a
            ``rest_length`` of ``None`` means the initial distance.
          mass: optional per-point masses (default 1).
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        n = len(pts)
        if len(springs) == 0:
            raise ValueError("a robot needs at least one spring")
        a = np.array([int(s[0]) for s in springs])
        b = np.array([int(s[1]) for s in springs])
        if np.any(a < 0) or np.any(b < 0) or np.any(a >= n) or np.any(b >= n) or np.any(a == b):
            raise ValueError("spring endpoints must be distinct node indices in [0, %d)" % n)
        rest = np.array(
            [np.linalg.norm(pts[s[0]] - pts[s[1]]) if s[2] is None else float(s[2]) for s in springs]
        )
        stiff = np.array([float(s[3]) for s in springs])
        act = np.array([bool(s[4]) for s in springs])
        m = np.ones(n) if mass is None else np.asarray(mass, dtype=np.float64).reshape(n)
        if np.any(rest <= 0) or np.any(stiff <= 0) or np.any(m <= 0):
            raise ValueError("rest lengths, stiffnesses and masses must be positive")
        return Model(pts, a, b, rest, stiff, act, m)

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_springs(self) -> int:
        return int(self.a.shape[0])

    @property
    def n_actuators(self) -> int:
        return int(self.actuated.sum())

    @property
    def actuator_springs(self) -> np.ndarray:
        """Spring index of each actuator, in spring order."""
        return np.flatnonzero(self.actuated)

    @property
    def actuators_first(self) -> bool:
        """True if springs ``0 .. n_act-1`` are exactly the actuators (the fast path)."""
        return bool(np.all(self.actuated[: self.n_actuators]))

    def actuators_first_order(self) -> tuple["Model", np.ndarray]:
        """The same robot with actuators renumbered first (stable), and the permutation.

        Returns ``(model2, perm)`` with ``model2`` spring ``i`` = spring ``perm[i]``
        of ``self``; the simulation is identical, only faster.
        """
        perm = np.concatenate([np.flatnonzero(self.actuated), np.flatnonzero(~self.actuated)])
        r = Model(
            self.points, self.a[perm], self.b[perm], self.rest_length[perm],
            self.stiffness[perm], self.actuated[perm], self.mass,
        )
        return r, perm


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Params:
    """Physical design parameters, batch trailing.

    Attributes:
      l0: ``(S, B)`` rest lengths.
      k: ``(S, B)`` stiffnesses.
      A: ``(n_act, B)`` strain amplitudes.
      omega: ``(n_act, B)`` angular frequencies (rad/s).
      phi: ``(n_act, B)`` phases (rad).
    """

    l0: jax.Array
    k: jax.Array
    A: jax.Array
    omega: jax.Array
    phi: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class State:
    """Engine state, batch trailing.

    Attributes:
      x: ``(N, 2, B)`` positions.
      v: ``(N, 2, B)`` velocities.
      diverged: ``(B,)`` bool, set once a spring exceeded the divergence ratio.
      max_ratio: ``(B,)`` largest ``length / nominal length`` seen so far.
    """

    x: jax.Array
    v: jax.Array
    diverged: jax.Array
    max_ratio: jax.Array


_TWO_PI = 2 * math.pi
# Taylor coefficients of sin up to x^11 on [-pi/2, pi/2] (max abs error 5.7e-8).
_SIN_COEFFS = tuple((-1) ** i / math.factorial(2 * i + 1) for i in range(6))


def fast_sin(x):
    """``sin(x)`` by range reduction to ``[-pi/2, pi/2]`` and an odd polynomial."""
    r = x - _TWO_PI * jnp.round(x * (1 / _TWO_PI))
    half = math.pi / 2
    r = jnp.where(r > half, math.pi - r, jnp.where(r < -half, -math.pi - r, r))
    r2 = r * r
    p = _SIN_COEFFS[-1]
    for c in reversed(_SIN_COEFFS[:-1]):
        p = p * r2 + c
    return r * p


def init(model: Model, batch: int, dtype=jnp.float32) -> State:
    """Rest state: nodes at ``model.points``, zero velocity, not diverged."""
    x = jnp.broadcast_to(jnp.asarray(model.points, dtype)[:, :, None], (model.n_nodes, 2, batch))
    return State(
        x=x,
        v=jnp.zeros_like(x),
        diverged=jnp.zeros((batch,), bool),
        max_ratio=jnp.ones((batch,), dtype),
    )


def _spring_lengths(model: Model, x):
    ends = x[np.concatenate([model.a, model.b])]  # one gather: (2S, 2, B)
    d = ends[: model.n_springs] - ends[model.n_springs :]  # (S, 2, B)
    length = jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) + 1e-4
    return d, length


def _strain_check(model: Model, cfg: Config, length, state: State):
    inv_nom = jnp.asarray(1.0 / model.rest_length, length.dtype)[:, None]
    ratio = jnp.max(jax.lax.stop_gradient(length) * inv_nom, axis=0)  # (B,)
    bad = ~(ratio <= cfg.divergence_ratio)  # catches NaN too
    return state.diverged | bad, jnp.maximum(state.max_ratio, jnp.where(bad, state.max_ratio, ratio))


def step(model: Model, cfg: Config, params: Params, state: State, t) -> State:
    """One transition ``x_t -> x_{t+1}``; ``t`` is the integer step index."""
    dtype = state.x.dtype
    dt = cfg.dt
    d, length = _spring_lengths(model, state.x)
    diverged, max_ratio = _strain_check(model, cfg, length, state)

    n_act = model.n_actuators
    if n_act:
        phase = params.omega * (jnp.asarray(t, dtype) * dt) + params.phi
        s = fast_sin(phase) if cfg.fast_sin and dtype == jnp.float32 else jnp.sin(phase)
        act = params.A * s  # (n_act, B)
        if model.actuators_first:
            target = jnp.concatenate([params.l0[:n_act] * (1 + act), params.l0[n_act:]], axis=0)
        else:
            # Row n_act is the passive springs' zero actuation.
            slot = np.full(model.n_springs, n_act)
            slot[model.actuator_springs] = np.arange(n_act)
            act = jnp.concatenate([act, jnp.zeros_like(act[:1])], axis=0)[slot]
            target = params.l0 * (1 + act)
    else:
        target = params.l0
    f = params.k * (length - target) / length  # (S, B)
    force = f[:, None, :] * d  # (S, 2, B): force on b; -force on a
    node_force = jax.ops.segment_sum(
        jnp.concatenate([-force, force], axis=0),
        np.concatenate([model.a, model.b]),
        num_segments=model.n_nodes,
        indices_are_sorted=False,
    )
    inv_m = jnp.asarray(1.0 / model.mass, dtype)[:, None, None]
    g = jnp.asarray([0.0, cfg.gravity], dtype)[None, :, None]
    v = cfg.damping * state.v + dt * (g + node_force * inv_m)
    x_free = state.x + dt * v
    if cfg.contact:
        vy = v[:, 1]
        hit = (x_free[:, 1] < cfg.ground) & (vy < -1e-4)  # (N, B)
        toi = -(state.x[:, 1] - cfg.ground) / jnp.where(hit, vy, -1.0)
        hit2 = hit[:, None, :]
        x_new = jnp.where(hit2, state.x + toi[:, None, :] * v, x_free)
        v = jnp.where(hit2, 0.0, v)
    else:
        x_new = x_free
    frozen = diverged[None, None, :]
    return State(
        x=jnp.where(frozen, state.x, x_new),
        v=jnp.where(frozen, state.v, v),
        diverged=diverged,
        max_ratio=max_ratio,
    )


def finalize(model: Model, cfg: Config, state: State) -> State:
    """The strain check of the last state (``step`` checks the state it starts from)."""
    _, length = _spring_lengths(model, state.x)
    diverged, max_ratio = _strain_check(model, cfg, length, state)
    return dataclasses.replace(state, diverged=diverged, max_ratio=max_ratio)


def simulate(model: Model, cfg: Config, params: Params, n_steps: int, state: State | None = None,
             checkpoint_every: int = 2) -> State:
    """``n_steps`` transitions from ``state`` (default :func:`init`), then :func:`finalize`.

    Memory-bounded reverse mode: the state is stored once per chunk of
    ``checkpoint_every`` steps (:func:`codescape.physics.scan.simulate`).
    """
    if state is None:
        state = init(model, params.l0.shape[-1], params.l0.dtype)
    state = scan.simulate(lambda s, t: step(model, cfg, params, s, t), state, n_steps, checkpoint_every)
    return finalize(model, cfg, state)


def trajectory(model: Model, cfg: Config, params: Params, n_steps: int, every: int = 1):
    """Frames of a run from :func:`init` (:func:`codescape.physics.scan.trajectory`).

    Returns:
      ``(frames, times, final)``: ``frames.x`` is ``(n_frames, N, 2, B)``;
      ``final`` has been through :func:`finalize`.
    """
    state = init(model, params.l0.shape[-1], params.l0.dtype)
    frames, times, final = scan.trajectory(lambda s, t: step(model, cfg, params, s, t), state, n_steps, every)
    return frames, times, finalize(model, cfg, final)
