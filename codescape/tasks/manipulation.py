"""Manipulation co-design tasks (paper section "Manipulation"; ``docs/physics-manipulation.md``).

Two soft ladder fingers hang from mounts on either side of a rigid ellipse that
rests on the ground between two walls; they must turn it to ``theta_target``
(90 degrees for Manipulation_216, 180 for Manipulation_320) and hold it while
random torques act on it in the second half of the run. Physics:
:mod:`codescape.physics.pbd`.

Design vector (normalised box; finger 0 = left, finger 1 = right)::

    [finger 0: k of its springs (creation order), l0 of its blocks, w of its blocks, d...,
     finger 1: the same,
     kappa[finger, half, keyframe] (finger-major, upper half first)]

* ``k``: nominal x [0.67, 1.33]; nominal 2e4 for side springs, 1e4 for rungs
  and diagonals (``k dt^2 / m`` <= 0.43);
* ``l0``: 0.35 x [0.75, 1.25]; ``w``: 1.0 x [0.9, 1.1] (a block's new rung has
  its width; the base rung has block 0's);
* ``d``: the finger centre's distance from the centre line, in [3.35, 5.85]
  (left finger at -d, right at +d); Manipulation_320 adds the tip clearance
  above the ground, in [0.2, 2.0] (Manipulation_216 uses ``clearance``, 0.5);
  with these bounds no finger touches the object (|x| <= 2.75 incl. radius),
  the ground or a wall at t = 0 for any design in the box;
* ``kappa``: target curvature keyframes per unit length in [-0.45, 0.45]
  (Manipulation_216) or [-0.4, 0.4] (Manipulation_320), ``K`` = 4 (216) or 5
  (320) per finger half, at steps ``(k + 1) / K * T / 2``, linearly
  interpolated from an implicit 0 at t = 0 and held after the last. The paper
  says the curvatures are updated "five times"; Manipulation_216's 216
  dimensions leave room for four (2 x 2 x 4 = 16 control coordinates), so it
  has four, and Manipulation_320 the paper's five.

Dimensions: 216 = 2 x (71 + 14 + 14 + 1) + 2 x 2 x 4; 320 = 2 x (106 + 21 + 21 + 2) + 2 x 2 x 5.

Horizon: ``steps`` = 2400 positions (the paper's T = 2400), so 2399 steps of the
engine from the rest state to ``theta_T``.

Environments (``n_envs`` = 20, drawn once from ``env_seed``): semi-major axis
``2.0 x U(0.85, 1.15)``, semi-minor 1.2, start x ``U(-0.4, 0.4)`` resting on the
ground, theta_0 = 0; from step ``T / 2`` on a piecewise-constant torque re-drawn
every 100 steps from ``U(-4 M g, 4 M g)``.

Loss, Eq. (2): the mean over environments of ``theta_err^2 + f_contact`` with
``theta_err = theta_target - theta_T`` (theta unwrapped: it is integrated, never
wrapped) and ``f_contact`` = sum over fingers of the smallest finger-object
signed distance (surface gap) at ``T``. Out-of-box coordinates are clipped; a
non-finite loss becomes ``diverged_loss`` with zero gradient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..physics import ladder
from ..physics import pbd
from .base import Task, TaskInfo
from .registry import register
from .space import DesignSpace, clip_to_box

__all__ = ["ManipulationConfig", "ManipulationTask", "ManipulationRollout"]

SPECS = {
    "manipulation_216": dict(nb=14, keyframes=4, mount_height=False, target=math.pi / 2, kappa_max=0.45),
    "manipulation_320": dict(nb=21, keyframes=5, mount_height=True, target=math.pi, kappa_max=0.4),
}

#: The paper's population and region samples (sections "Benchmarks", "Sampling Gradients Across Regions").
INFO = {
    "manipulation_216": TaskInfo(population=500, region_samples=250, description="turn an ellipse 90 degrees",
                                 small={"steps": 60, "n_envs": 2}),
    "manipulation_320": TaskInfo(population=500, region_samples=350, description="turn an ellipse 180 degrees",
                                 small={"steps": 60, "n_envs": 2}),
}


@dataclass(frozen=True)
class ManipulationConfig:
    """Configuration; defaults are the paper's (T, dt, damping, 20 environments).

    Memory of reverse mode: the state is stored every ``checkpoint_every``
    steps (``checkpoint_group > 1`` nests a second checkpoint level), and
    value-and-grad runs in sequential sub-batches of ``vg_sub_batch`` designs
    per device; the loss likewise in sub-batches of ``loss_sub_batch``. Small
    sub-batches are also faster here (most likely the arrays stay in cache): 10 designs
    per device against 25 gave 100 against 130 ms per design and 600 steps
    (``docs/performance.md``).

    Attributes:
      steps: simulated positions ``T`` (``T - 1`` steps).
      n_envs, env_seed: the environments (drawn once from the seed).
      torque_scale: torques are uniform in ``+-torque_scale M |g|``.
      torque_every: steps per piecewise-constant torque segment.
      refinement: how many times smaller than the paper's this configuration's time step is
        (:meth:`refined` sets it): the actuation keyframes and the first torque step sit at
        ``refinement`` times the step they take at the coarse step, the same instants.
      clearance: tip clearance above the ground (Manipulation_216; a design
        parameter of Manipulation_320).
      kappa_max: the curvature range is ``[-kappa_max, kappa_max]``; None: the
        task's (0.45 for Manipulation_216, 0.4 for Manipulation_320, so that a
        finger of the shortest blocks can curl 90 degrees either way).
      diverged_loss: the finite loss of a failed design.
      physics: the engine's :class:`~codescape.physics.pbd.Config` (``dt``,
        ``damping``, ``gravity``, ``radius``, ``friction``, ``buckling``,
        ``buckling_passes``, ``wall``, ``object_mass``, ``finger_contact`` and
        the contact settings).
    """

    steps: int = 2400
    n_envs: int = 20
    env_seed: int = 0
    torque_scale: float = 4.0
    torque_every: int = 100
    clearance: float = 0.5
    kappa_max: float | None = None
    checkpoint_every: int = 1
    checkpoint_group: int = 0
    vg_sub_batch: int = 10
    loss_sub_batch: int = 10
    diverged_loss: float = 100.0
    batch_multiple: int = 1
    refinement: int = 1
    physics: pbd.Config = field(default_factory=pbd.Config)

    def __post_init__(self):
        if self.steps < 4 or self.n_envs < 1:
            raise ValueError(f"steps must be >= 4 and n_envs >= 1; got steps={self.steps}, n_envs={self.n_envs}")
        if self.refinement < 1 or (self.steps - 1) % self.refinement:
            raise ValueError(f"refinement must be >= 1 and divide steps - 1 (a refined step count is (T - 1) k + 1); "
                             f"got steps={self.steps}, refinement={self.refinement}")
        for k in ("vg_sub_batch", "loss_sub_batch"):
            if getattr(self, k) < 0:
                raise ValueError(f"{k} must be >= 0 (0: one batch), got {getattr(self, k)}")
        if self.physics.wall - self.physics.radius < 5.85 + 0.55:
            raise ValueError(
                f"wall must be >= {5.85 + 0.55 + self.physics.radius:.2f}: the box lets a finger reach |x| = 6.4"
            )

    @property
    def half(self) -> int:
        """The step of the first torque (half the coarse horizon, ``refinement`` steps per coarse one)."""
        return ((self.steps - 1) // self.refinement + 1) // 2 * self.refinement

    def refined(self, factor: int) -> dict:
        """The overrides that simulate the same task over the same span of time with a ``factor``
        times smaller time step: ``dt / factor``, ``(steps - 1) factor + 1`` positions,
        ``damping ** (1 / factor)`` per step (the same damping per second), a torque segment
        ``factor`` times as many steps long and the keyframes at the same instants."""
        return {"steps": (self.steps - 1) * factor + 1, "dt": self.physics.dt / factor,
                "damping": self.physics.damping ** (1.0 / factor), "torque_every": self.torque_every * factor,
                "refinement": self.refinement * factor}


@dataclass(frozen=True)
class ManipulationRollout:
    """All environments of one design, with what it takes to draw them.

    Attributes:
      name: the task's name.
      fingers: ``(F, P, 2, E)`` particle positions of ``F`` frames.
      centre: ``(F, 2, E)``; theta: ``(F, E)``; torque: ``(F, E)`` on the object.
      times: ``(F,)`` time of each frame (s).
      a, b: ``(E,)`` ellipse semi-axes.
      springs: ``(S, 2)`` particle indices (creation order); upper: ``(S,)`` bool,
        springs of a finger's upper half; fixed: ``(P,)`` bool, the mount rungs.
      wall: the walls' ``|x|``; theta_target (rad); torque_max: the torque range.
      loss: the design's loss.
    """

    name: str
    fingers: np.ndarray
    centre: np.ndarray
    theta: np.ndarray
    torque: np.ndarray
    times: np.ndarray
    a: np.ndarray
    b: np.ndarray
    springs: np.ndarray
    upper: np.ndarray
    fixed: np.ndarray
    wall: float
    theta_target: float
    torque_max: float
    loss: float


class ManipulationTask(Task):
    """Two-finger ellipse rotation; see the module docstring."""

    def __init__(self, name: str, config: ManipulationConfig | None = None):
        spec = SPECS[name]
        self.name = name
        self.config = cfg = config or ManipulationConfig()
        self.info = INFO[name]
        self.ladder = ladder.Ladder(spec["nb"])
        self.K = spec["keyframes"]
        self.mount_height = spec["mount_height"]
        self.theta_target = spec["target"]
        self.kappa_max = float(spec["kappa_max"] if cfg.kappa_max is None else cfg.kappa_max)
        self.worst_loss = float(cfg.diverged_loss)
        self.batch_multiple = int(cfg.batch_multiple)
        self.vg_sub_batch = int(cfg.vg_sub_batch)
        self.loss_sub_batch = int(cfg.loss_sub_batch)
        self.space = self._space()
        self.model = pbd.Model(
            ladder=self.ladder,
            keyframe_steps=np.array([(k + 1) * cfg.half / self.K for k in range(self.K)]),
            upper=self.ladder.nb // 2,
            torque_start=cfg.half,
            torque_every=cfg.torque_every,
            contact_from=self.contact_from(),
        )
        self._envs()

    # ------------------------------------------------------------ layout
    def _space(self) -> DesignSpace:
        lad, nb = self.ladder, self.ladder.nb
        kinds = [s[2] for s in lad.creation_springs()[: lad.springs_per_finger]]
        k_nom = np.array([2e4 if k.startswith("side") else 1e4 for k in kinds])
        lo, hi, names = [], [], []
        for f in range(2):
            lo += list(0.67 * k_nom) + [0.35 * 0.75] * nb + [0.9] * nb + [3.35]
            hi += list(1.33 * k_nom) + [0.35 * 1.25] * nb + [1.1] * nb + [5.85]
            names += [f"f{f}.k[{i}:{kinds[i]}]" for i in range(len(kinds))]
            names += [f"f{f}.l0[{b}]" for b in range(nb)] + [f"f{f}.w[{b}]" for b in range(nb)] + [f"f{f}.d"]
            if self.mount_height:
                lo.append(0.2)
                hi.append(2.0)
                names.append(f"f{f}.clearance")
        n_morph = len(lo)
        km = self.kappa_max
        for f in range(2):
            for h, hname in enumerate(("upper", "lower")):
                for k in range(self.K):
                    lo.append(-km)
                    hi.append(km)
                    names.append(f"f{f}.kappa.{hname}[{k}]")
        morph = np.arange(len(lo)) < n_morph
        return DesignSpace(lo, hi, morph, names)

    def contact_from(self, stretch: float = 1.5) -> int:
        """The first rung that can touch the other finger, from the box: rung
        ``r`` lies within ``stretch x`` its largest arc length of its mount, and
        the mounts are at least ``2 d_min`` apart; a rung is reachable if its
        reach plus the other finger's whole reach, both half-widths and two
        radii cover that distance."""
        lo, hi = self.space.lower, self.space.upper
        parts_hi = self.split(jnp.asarray(hi)[:, None])
        parts_lo = self.split(jnp.asarray(lo)[:, None])
        l0_max = float(np.max(np.asarray(parts_hi["l0"])))
        w_max = float(np.max(np.asarray(parts_hi["w"])))
        d_min = float(np.min(np.asarray(parts_lo["d"])))
        nb, r = self.ladder.nb, self.config.physics.radius
        other = stretch * nb * l0_max + w_max / 2
        for rung in range(1, nb + 1):
            if stretch * rung * l0_max + w_max / 2 + other + 2 * r >= 2 * d_min:
                return rung
        return nb

    def _envs(self):
        cfg = self.config
        rng = np.random.default_rng(cfg.env_seed)
        E = cfg.n_envs
        self.env_a = 2.0 * rng.uniform(0.85, 1.15, E)
        self.env_b = np.full(E, 1.2)
        self.env_x = rng.uniform(-0.4, 0.4, E)
        n_seg = max(1, -(-(cfg.steps - self.model.torque_start) // cfg.torque_every))
        tmax = cfg.torque_scale * cfg.physics.object_mass * abs(cfg.physics.gravity)
        self.env_torque = rng.uniform(-tmax, tmax, (n_seg, E))

    def split(self, P):
        """Physical design ``P`` ``(dim, B)`` -> dict of per-finger arrays (batch trailing)."""
        lad, nb = self.ladder, self.ladder.nb
        spf = lad.springs_per_finger
        per = spf + 2 * nb + (2 if self.mount_height else 1)
        k, l0, w, d, clr = [], [], [], [], []
        for f in range(2):
            o = f * per
            k.append(P[o : o + spf])
            l0.append(P[o + spf : o + spf + nb])
            w.append(P[o + spf + nb : o + spf + 2 * nb])
            d.append(P[o + spf + 2 * nb])
            clr.append(P[o + spf + 2 * nb + 1] if self.mount_height else jnp.full_like(P[0], self.config.clearance))
        kappa = P[2 * per :].reshape(2, 2, self.K, -1)
        return dict(k=jnp.concatenate(k), l0=jnp.stack(l0), w=jnp.stack(w), d=jnp.stack(d), clearance=jnp.stack(clr),
                    kappa=kappa)

    def initial_positions(self, parts):
        """Particle positions ``(P, 2, B)`` of the straight fingers."""
        lad = self.ladder
        l0, w, d, clr = parts["l0"], parts["w"], parts["d"], parts["clearance"]
        W = jnp.concatenate([w[:, :1], w], axis=1)  # rung widths (2, nb + 1, B)
        depth = jnp.concatenate([jnp.zeros_like(l0[:, :1]), jnp.cumsum(l0, axis=1)], axis=1)
        y = (clr + jnp.sum(l0, axis=1))[:, None] - depth  # (2, nb + 1, B)
        cx = jnp.stack([-d[0], d[1]])[:, None]  # (2, 1, B)
        xs = jnp.stack([cx - W / 2, cx + W / 2], axis=2)  # (2, nb+1, 2 sides, B)
        ys = jnp.stack([y, y], axis=2)
        pos = jnp.stack([xs, ys], axis=3)  # (2, nb+1, 2, 2 coords, B)
        return pos.reshape(lad.n_particles, 2, -1)

    def to_params(self, X):
        """Engine parameters and initial state for designs ``X`` ``(B, dim)``: trailing axis N = B x E.

        Returns ``(params, state, bad)``; ``bad`` ``(B,)`` flags rows with
        non-finite entries (replaced by the box centre); rows are clipped to the box.
        """
        cfg, lad = self.config, self.ladder
        bad = ~jnp.all(jnp.isfinite(X), axis=1)
        X = jnp.where(bad[:, None], 0.0, clip_to_box(X))
        P = self.space.to_physical(X).T
        parts = self.split(P)
        x0 = self.initial_positions(parts)  # (P, 2, B)
        a_idx, b_idx = lad.sim_endpoints()
        perm = lad.sim_order()
        k_sim = parts["k"][perm]
        dvec = x0[a_idx] - x0[b_idx]
        rest = jnp.sqrt(jnp.sum(dvec**2, axis=1))
        tri = lad.triangles()
        p1, p2, p3 = x0[tri[:, 0]], x0[tri[:, 1]], x0[tri[:, 2]]
        area = 0.5 * ladder.cross2(p2[:, 0] - p1[:, 0], p2[:, 1] - p1[:, 1], p3[:, 0] - p1[:, 0], p3[:, 1] - p1[:, 1])
        W = jnp.concatenate([parts["w"][:, :1], parts["w"]], axis=1)
        wmean = 0.5 * (W[:, :-1] + W[:, 1:])
        E = cfg.n_envs
        rep = lambda a: jnp.repeat(a, E, axis=-1)  # design-major: n = b * E + e
        B = X.shape[0]
        tile = lambda a: jnp.tile(jnp.asarray(a, X.dtype), (B,))
        params = pbd.Params(
            k=rep(k_sim), rest=rep(rest), l0=rep(parts["l0"]), w=rep(wmean), kappa=rep(parts["kappa"]),
            a=tile(self.env_a), b=tile(self.env_b),
            torque=jnp.tile(jnp.asarray(self.env_torque, X.dtype), (1, B)), rest_area=rep(area),
        )
        state = pbd.init(rep(x0), jnp.stack([tile(self.env_x), tile(self.env_b)]))
        (params, state) = jax.lax.optimization_barrier((params, state))
        return params, state, bad

    def env_losses(self, params: pbd.Params, state: pbd.State):
        """``(N,)`` per-environment ``theta_err^2 + f_contact`` (the summand of Eq. (2))."""
        err = self.theta_target - state.obj.theta
        d, _ = ladder.ellipse_sdf(state.x, state.obj.c, state.obj.theta, params.a, params.b)
        n = self.ladder.n_particles // 2
        gap = d - self.config.physics.radius
        contact = jnp.min(gap[:n], axis=0) + jnp.min(gap[n:], axis=0)
        return err**2 + contact

    def _loss(self, params, final: pbd.State, bad, B: int):
        """Eq. (2): the mean over environments; failed designs get ``worst_loss`` (zero gradient)."""
        per_env = self.env_losses(params, final).reshape(B, self.config.n_envs)
        loss = jnp.mean(per_env, axis=1)
        ok = jnp.isfinite(loss) & ~bad & ~jnp.any(final.diverged.reshape(B, -1), axis=1)
        return jnp.where(ok, jnp.where(ok, loss, 0.0), jnp.asarray(self.worst_loss, loss.dtype))

    def _batch_loss(self, X):
        params, state, bad = self.to_params(X)
        cfg = self.config
        final = pbd.simulate(self.model, cfg.physics, params, state, cfg.steps - 1, cfg.checkpoint_every,
                             cfg.checkpoint_group)
        return self._loss(params, final, bad, X.shape[0])

    def state_trajectory(self, x, every: int):
        params, state, _ = self.to_params(x[None])
        traj, times, _ = pbd.trajectory(self.model, self.config.physics, params, state, self.config.steps - 1, every)
        F = traj.x.shape[0]  # finger particles, the object's centre and angle, every environment
        return times, jnp.concatenate([traj.x.reshape(F, -1), traj.obj.c.reshape(F, -1), traj.obj.theta.reshape(F, -1)], 1)

    def rollout(self, x, frames: int | None = None) -> ManipulationRollout:
        """All environments of one design; about ``frames`` frames (None: every step)."""
        x = self._check_design(x)
        cfg, n = self.config, self.config.steps - 1
        every = 1 if not frames else max(1, n // max(int(frames), 1))

        def build():
            def fn(x):
                params, state, bad = self.to_params(x[None])
                traj, times, final = pbd.trajectory(self.model, cfg.physics, params, state, n, every)
                tau = jax.vmap(lambda t: pbd.torque_at(params.torque, t, self.model.torque_start, cfg.torque_every))(times)
                return traj.x, traj.obj.c, traj.obj.theta, tau, times, self._loss(params, final, bad, 1)[0]

            return jax.jit(fn)

        xs, c, th, tau, times, loss = self._cached(("rollout", every), build)(x)
        creation = self.ladder.creation_springs()
        block = np.array([s[4] for s in creation])
        return ManipulationRollout(
            name=self.name, fingers=np.asarray(xs), centre=np.asarray(c), theta=np.asarray(th),
            torque=np.asarray(tau), times=np.asarray(times) * cfg.physics.dt, a=self.env_a, b=self.env_b,
            springs=np.array([(s[0], s[1]) for s in creation]), upper=block < self.model.upper,
            fixed=self.ladder.fixed(), wall=float(cfg.physics.wall), theta_target=float(self.theta_target),
            torque_max=float(np.abs(self.env_torque).max()), loss=float(loss),
        )


for _name in SPECS:
    register(_name, (lambda n: (lambda cfg: ManipulationTask(n, cfg)))(_name), ManipulationConfig)
