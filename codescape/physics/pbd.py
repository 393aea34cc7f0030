"""Soft ladder fingers and a rigid ellipse: explicit springs plus position-based dynamics.

One step (``docs/physics-manipulation.md`` has the full account and every choice):

1. :func:`integrate_fingers`: spring forces towards the curvature-dependent rest
   lengths, gravity, velocity damping, semi-implicit Euler prediction of the
   finger particles (the mount rungs stay fixed);
2. :func:`predict_object`: the ellipse's free motion under gravity, damping and
   the environment's torque;
3. :func:`project_object_contacts`: finger particles out of the ellipse (its
   approximate signed distance), equal and opposite corrections and friction
   through inverse mass and inertia, shared by a smooth contact count;
4. :func:`project_finger_contacts`: each finger's particles out of the other
   finger's boundary polyline (compliant, C1 onset, friction);
5. :func:`project_particle_environment`: particles above the ground and
   inside the walls (with friction);
6. :func:`project_object_environment`: the ellipse above the ground and inside
   the walls (rigid contact at its support point, with friction);
7. :func:`project_buckling`: Jacobi passes keep each block triangle's signed
   area above ``buckling`` x its rest area;
8. velocities from positions, ``(x_new - x_old) / dt``; the ``diverged`` flag.

Stage 3 works only on the samples that touch the object, stage 7 is skipped where no
triangle of the device's batch buckles (``Config.skip_inactive``; :func:`step_activity`).

The interface every engine in :mod:`codescape.physics` shares: :class:`Config`
(static settings), :class:`Model` (static topology and schedules),
:class:`Params` (what a design and an environment set, traced arrays),
:class:`State` (with a ``diverged`` flag), ``init``, ``step``, ``simulate``,
``trajectory``.

Layout: batch trailing (``(n_particles, 2, N)``) with ``N`` = designs x
environments.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import scan
from .xla import chunk_size, on_chunks, unless
from .buckling import block_slack, block_vertices, buckling_setup, passes
from .contact import contact_count, fingers_near, object_increments, project_finger_contacts
from .ladder import Ladder, curvature, ellipse_inertia, ellipse_sdf_xy, onto_rungs, rest_lengths, rung_rows
from .walls import project_object_environment, project_particle_environment

__all__ = [
    "Config", "Model", "Params", "ObjectState", "State", "init", "step", "step_activity", "simulate", "trajectory",
    "torque_at", "object_near", "object_contacts_active", "buckling_active",
    "spring_forces", "integrate_fingers", "predict_object", "project_object_contacts", "project_finger_contacts",
    "fingers_near", "contact_count", "FINGER_CONTACTS",
    "project_particle_environment", "project_object_environment", "project_buckling",
]


FINGER_CONTACTS = ("surface", "none")


@dataclass(frozen=True)
class Config:
    """Static physics settings (units: the nominal block width = 1; seconds).

    Attributes:
      dt, damping, gravity: integration (gravity 2.0 units/s^2: at 9.81 the
        fingers' curl falls short).
      radius: particle contact radius.
      friction: Coulomb-like coefficient (tangential correction <= mu x penetration),
        for every contact (object, other finger, ground, walls).
      buckling: minimum block-triangle area as a fraction of its rest area.
      buckling_passes: Jacobi passes of the buckling projection (one is not strict).
      wall: side walls at x = +-wall.
      object_mass: ellipse mass (inertia M (a^2 + b^2) / 4).
      finger_contact: ``"surface"`` (each particle against the other finger's
        boundary polyline) or ``"none"``.
      contact_compliance: XPBD compliance ``alpha`` of the finger-finger contact
        (``alpha / dt^2`` joins the denominator).
      contact_onset: depth over which a finger-finger correction ramps in (C1:
        the correction is ``pen^2 / (2 onset)`` below it, ``pen - onset / 2`` beyond).
      contact_window: half-width of the smooth hand-over between neighbouring
        boundary segments at their shared vertex (length units).
      contact_depth: deepest penetration a boundary segment still claims (below
        half the narrowest block, so a particle never answers to the far side).
      contact_compact: the finger-finger pass gathers the samples whose fingers
        are near into chunks of this fraction of the device's batch and skips
        empty chunks (the same result, less work); 0: one chunk of the whole batch.
      skip_inactive: work only where a constraint can act, with the same result
        and gradient up to round-off (an inactive constraint corrects nothing and
        passes the cotangent through): the object contacts correct only the
        samples with a particle within ``skip_margin`` of the ellipse, and the
        buckling passes are skipped (``cond``) in a step where every triangle of
        the device's batch is ``skip_margin`` above its floor; False: both run on
        the whole batch every step.
      skip_margin: how far (length units; area units for buckling) from acting a
        constraint must be for its work to be skipped.
      object_compact: with ``skip_inactive``, the object contacts correct only the
        samples with a particle near the ellipse, gathered into chunks of this
        fraction of the device's batch (empty chunks skipped); 0: one chunk of the
        whole batch (the pass skipped only where no sample is near).
    """

    dt: float = 0.004
    damping: float = 0.98
    gravity: float = -2.0
    radius: float = 0.05
    friction: float = 0.8
    buckling: float = 0.2
    buckling_passes: int = 2
    wall: float = 6.5
    object_mass: float = 20.0
    finger_contact: str = "surface"
    contact_compliance: float = 1e-6
    contact_onset: float = 0.03
    contact_window: float = 0.05
    contact_depth: float = 0.3
    contact_compact: float = 1 / 16
    skip_inactive: bool = True
    skip_margin: float = 1e-4
    object_compact: float = 1 / 4

    def __post_init__(self):
        if self.finger_contact not in FINGER_CONTACTS:
            raise ValueError(f"finger_contact must be one of {FINGER_CONTACTS}, got {self.finger_contact!r}")
        for k in ("contact_compliance", "contact_onset", "contact_window", "contact_compact", "skip_margin",
                  "object_compact"):
            if getattr(self, k) < 0:
                raise ValueError(f"{k} must be >= 0, got {getattr(self, k)}")
        for k in ("contact_compact", "object_compact"):
            if getattr(self, k) > 1:
                raise ValueError(f"{k} must be in [0, 1] (a fraction of the batch), got {getattr(self, k)}")
        if not 0 < self.contact_depth < 0.45:
            raise ValueError(f"contact_depth must be in (0, 0.45) (half the narrowest block), got {self.contact_depth}")


@dataclass(frozen=True, eq=False)
class Model:
    """Static topology and schedules of one scene.

    Attributes:
      ladder: the two fingers' :class:`~codescape.physics.ladder.Ladder`.
      keyframe_steps: ``(K,)`` steps of the curvature keyframes (an implicit 0 at t = 0).
      upper: blocks ``0 .. upper - 1`` (from the mount) form a finger's upper half.
      torque_start: first step with an external torque on the object.
      torque_every: steps per piecewise-constant torque segment.
      contact_from: first rung (from the mount) whose particles can reach the
        other finger (the task derives it from its design box).
    """

    ladder: Ladder
    keyframe_steps: np.ndarray
    upper: int
    torque_start: int
    torque_every: int
    contact_from: int = 1


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Params:
    """Per-sample (trailing axis N) parameters of one simulation.

    Attributes:
      k: ``(S, N)`` stiffness, simulation order.
      rest: ``(S, N)`` straight rest lengths, simulation order.
      l0, w: ``(2, nb, N)`` block lengths and mean widths.
      kappa: ``(2, 2, K, N)`` keyframe curvatures (finger, half, keyframe).
      a, b: ``(N,)`` ellipse semi-axes.
      torque: ``(n_seg, N)`` torque of each segment after ``torque_start``.
      rest_area: ``(4 nb, N)`` signed rest areas of the block triangles.
    """

    k: jax.Array
    rest: jax.Array
    l0: jax.Array
    w: jax.Array
    kappa: jax.Array
    a: jax.Array
    b: jax.Array
    torque: jax.Array
    rest_area: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ObjectState:
    """Rigid ellipse: centre ``c`` (2, N), angle ``theta`` (N, unwrapped), velocities."""

    c: jax.Array
    theta: jax.Array
    v: jax.Array
    omega: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class State:
    """Fingers ``x``, ``v``: ``(n_particles, 2, N)``; the object; ``diverged`` ``(N,)``
    (set once any coordinate of the sample was not finite)."""

    x: jax.Array
    v: jax.Array
    obj: ObjectState
    diverged: jax.Array


def init(x0, c0) -> State:
    """Rest state: fingers at ``x0`` ``(P, 2, N)``, the object at centre ``c0`` ``(2, N)``, angle 0."""
    N = x0.shape[-1]
    obj = ObjectState(c=c0, theta=jnp.zeros(N, x0.dtype), v=jnp.zeros((2, N), x0.dtype), omega=jnp.zeros(N, x0.dtype))
    return State(x=x0, v=jnp.zeros_like(x0), obj=obj, diverged=jnp.zeros((N,), bool))


def torque_at(table, t, start: int, every: int):
    """Torque ``(N,)`` on the object at step ``t``: zero before ``start``, then the
    row of ``table`` ``(n_seg, N)`` for the current ``every``-step segment (the last held)."""
    seg = jnp.clip((jnp.asarray(t) - start) // every, 0, table.shape[0] - 1)
    return jnp.where(jnp.asarray(t) >= start, jax.lax.dynamic_index_in_dim(table, seg, keepdims=False), 0.0)


def _fixed(ladder: Ladder):
    return jnp.asarray(ladder.fixed())[:, None, None]


def _free(model: Model):
    """``(P, 1)`` 1 for the free particles, 0 for the mount rungs."""
    return jnp.asarray(~model.ladder.fixed(), jnp.float32)[:, None]


def _inertia(cfg: Config, params: Params):
    return ellipse_inertia(cfg.object_mass, params.a, params.b)


def spring_forces(ladder: Ladder, k, target, x):
    """Node forces ``(P, 2, N)`` of the springs ``k (l - target) d / l`` (simulation order
    ``(S, N)``), from the ladder's regular structure: every spring family is a difference
    of two shifted rung rows, and its forces go back onto the rungs by padding (no
    gather or scatter, so the backward pass has none either)."""
    nb = ladder.nb
    X = rung_rows(ladder, x)  # (2, nb + 1, 2 sides, 2, N)
    Lx, Rx = X[:, :, 0], X[:, :, 1]  # (2, nb + 1, 2, N)
    nr, ns = 2 * (nb + 1), 2 * nb
    sizes = [nr, ns, ns, ns, ns]
    cuts = np.cumsum(sizes)[:-1]
    ends = [  # (a, b) of each family, simulation order: rungs, sides -x, sides +x, diagonals a, b
        (Lx, Rx), (Lx[:, :-1], Lx[:, 1:]), (Rx[:, :-1], Rx[:, 1:]), (Lx[:, :-1], Rx[:, 1:]), (Rx[:, :-1], Lx[:, 1:]),
    ]
    forces = []
    for (a, b), kk, tt in zip(ends, jnp.split(k, cuts), jnp.split(target, cuts)):
        d = a - b
        length = jnp.sqrt(d[:, :, 0] ** 2 + d[:, :, 1] ** 2 + 1e-24) + 1e-6  # 1e-24: a finite derivative at zero length
        kk, tt = kk.reshape(length.shape), tt.reshape(length.shape)
        forces.append((kk * (length - tt) / length)[:, :, None] * d)  # on b; -force on a
    f_rung, f_s0, f_s1, f_da, f_db = forces
    # a spring's end a gets -force, its end b +force
    FL = -f_rung - onto_rungs(f_s0 + f_da, True) + onto_rungs(f_s0 + f_db, False)
    FR = f_rung - onto_rungs(f_s1 + f_db, True) + onto_rungs(f_s1 + f_da, False)
    return jnp.stack([FL, FR], axis=2).reshape(x.shape)


def integrate_fingers(model: Model, cfg: Config, params: Params, state: State, t):
    """Predicted particle positions ``(P, 2, N)``: springs, gravity, damping, Euler."""
    ladder, dt, x, v = model.ladder, cfg.dt, state.x, state.v
    free = (~_fixed(ladder)).astype(x.dtype)
    kappa = curvature(params, t, model.keyframe_steps, model.upper)
    node_f = spring_forces(ladder, params.k, rest_lengths(params, kappa), x)
    g = jnp.asarray([0.0, cfg.gravity], x.dtype)[None, :, None]
    v_new = cfg.damping * (v + dt * (g + node_f)) * free  # update, then damp
    return x + dt * v_new


def predict_object(model: Model, cfg: Config, params: Params, obj: ObjectState, t):
    """The ellipse's predicted centre ``(2, N)`` and angle ``(N,)``."""
    dt = cfg.dt
    tau = torque_at(params.torque, t, model.torque_start, model.torque_every)
    v = cfg.damping * (obj.v + dt * jnp.asarray([0.0, cfg.gravity], obj.c.dtype)[:, None])
    omega = cfg.damping * (obj.omega + dt * tau / _inertia(cfg, params))
    return obj.c + dt * v, obj.theta + dt * omega


def project_object_contacts(model: Model, cfg: Config, params: Params, state: State, p, c, th):
    """Finger particles out of the ellipse: equal and opposite corrections (Jacobi).

    Contact ``i`` with penetration ``pen_i`` and normal ``n_i`` gets
    ``lambda_i = pen_i / (1 + s w_i)``, ``w_i = 1/M + (r_i x n_i)^2 / I`` with the
    lever ``r_i`` from the centre to the particle and ``s`` the smooth contact
    count (:func:`contact_count`, mass splitting); the particle moves by
    ``lambda_i n_i``, the object by ``-lambda_i n_i / M`` and turns by
    ``-lambda_i (r_i x n_i) / I``. Friction likewise along the relative
    tangential motion, capped at ``friction x pen_i``. Returns ``(p, c, th)``.

    With ``cfg.skip_inactive`` only the samples where some particle comes within
    ``skip_margin`` of the ellipse (:func:`object_near`) are corrected, gathered
    into chunks of ``ceil(object_compact x N)`` of the device's batch ``N``
    (:func:`codescape.physics.xla.on_chunks`); the others would get no correction.
    """
    extra = (state.x, state.obj.c, state.obj.theta, params.a, params.b)
    if not cfg.skip_inactive:
        dp, dc, dth = object_increments(cfg, _free(model), p, c, th, *extra)
        return p + dp, c + dc, th + dth
    K = chunk_size(cfg.object_compact, p.shape[-1])
    return on_chunks(object_near(model, cfg, params, p, c, th), K,
                     lambda *a: object_increments(cfg, _free(model), *a), (p, c, th), extra)


def object_near(model: Model, cfg: Config, params: Params, p, c, th):
    """``(N,)`` True where some free particle of the sample is within ``skip_margin`` of
    touching the ellipse (only those get object-contact corrections)."""
    dist = ellipse_sdf_xy(p[:, 0], p[:, 1], c, th, params.a, params.b)[0]
    return jnp.any((dist < cfg.radius + cfg.skip_margin) & (_free(model) > 0), axis=0)


def object_contacts_active(model: Model, cfg: Config, params: Params, p, c, th):
    """True where some sample of the device batch gets object-contact corrections."""
    return jnp.any(object_near(model, cfg, params, p, c, th))


def buckling_active(model: Model, cfg: Config, params: Params, p):
    """True where some block triangle of the device batch is within ``skip_margin`` of its
    floor (else :func:`project_buckling` is skipped)."""
    _, _, sgn, floor = buckling_setup(model.ladder, cfg.buckling, params.rest_area, p.dtype)
    return jnp.any(block_slack(sgn, floor, *block_vertices(model.ladder, p)) < cfg.skip_margin)


def project_buckling(model: Model, cfg: Config, params: Params, p):
    """``buckling_passes`` Jacobi passes: each block triangle's signed area stays at or
    above ``buckling`` x its rest area (:func:`codescape.physics.buckling.passes`).

    Block ``b``'s triangles are (``L_b``, ``R_b``, ``L_b+1``) and (``R_b``, ``R_b+1``,
    ``L_b+1``) (:meth:`~codescape.physics.ladder.Ladder.triangles`); they are taken as
    shifted rung rows and their corrections go back by padding, as in :func:`spring_forces`.
    Skipped in a step where every triangle of the device batch is above its floor by
    ``skip_margin`` (``Config.skip_inactive``): then no pass corrects anything.
    """
    setup = buckling_setup(model.ladder, cfg.buckling, params.rest_area, p.dtype)
    run = lambda p: passes(model.ladder, cfg.buckling_passes, *setup, p)  # noqa: E731
    return unless(buckling_active(model, cfg, params, p), run, p) if cfg.skip_inactive else run(p)


def step(model: Model, cfg: Config, params: Params, state: State, t) -> State:
    """One explicit step plus one PBD projection of every constraint; ``t`` is the step index."""
    return step_activity(model, cfg, params, state, t)[0]


def step_activity(model: Model, cfg: Config, params: Params, state: State, t):
    """``(step(...), active)``: ``active`` says which skippable projections ran this step
    on the device batch, ``{"object_contacts": bool, "buckling": bool}``
    (:func:`object_contacts_active`, :func:`buckling_active`)."""
    p = integrate_fingers(model, cfg, params, state, t)
    c, th = predict_object(model, cfg, params, state.obj, t)
    active = {"object_contacts": object_contacts_active(model, cfg, params, p, c, th)}
    p, c, th = project_object_contacts(model, cfg, params, state, p, c, th)
    p = project_finger_contacts(model, cfg, state, p)
    p = project_particle_environment(model, cfg, state, p)
    c, th = project_object_environment(cfg, params, state.obj, c, th)
    active["buckling"] = buckling_active(model, cfg, params, p)
    p = project_buckling(model, cfg, params, p)

    o, dt = state.obj, cfg.dt
    obj = ObjectState(c=c, theta=th, v=(c - o.c) / dt, omega=(th - o.theta) / dt)
    finite = jnp.all(jnp.isfinite(p), axis=(0, 1)) & jnp.all(jnp.isfinite(c), axis=0) & jnp.isfinite(th)
    return State(x=p, v=(p - state.x) / dt, obj=obj, diverged=state.diverged | ~finite), active


def simulate(model: Model, cfg: Config, params: Params, state: State, n_steps: int,
             checkpoint_every: int = 2, checkpoint_group: int = 0) -> State:
    """``n_steps`` steps from ``state``, memory-bounded (:func:`codescape.physics.scan.simulate`)."""
    return scan.simulate(lambda s, t: step(model, cfg, params, s, t), state, n_steps, checkpoint_every,
                         checkpoint_group)


def trajectory(model: Model, cfg: Config, params: Params, state: State, n_steps: int, every: int = 1):
    """``(frames, times, final)`` of ``n_steps`` steps from ``state`` (:func:`codescape.physics.scan.trajectory`)."""
    return scan.trajectory(lambda s, t: step(model, cfg, params, s, t), state, n_steps, every)
