"""Manipulation co-design tasks (paper section "Manipulation"; spec ``manipulation.md``).

Two soft ladder fingers hang from mounts on either side of a rigid ellipse that
rests on the ground between two walls; they must turn it to ``theta_target``
(90 degrees for Manipulation_216, 180 for Manipulation_320) and hold it while
random torques act on it in the second half of the run. Physics:
:mod:`codescape.tasks.pbd`.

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
* ``kappa``: target curvature keyframes in [-0.4, 0.4] per unit length,
  ``K`` = 4 (216) or 5 (320) per finger half, at steps ``(k + 1) / K * T / 2``,
  linearly interpolated from an implicit 0 at t = 0 and held after the last.

Dimensions: 216 = 2 x (71 + 14 + 14 + 1) + 2 x 2 x 4; 320 = 2 x (106 + 21 + 21 + 2) + 2 x 2 x 5.

Environments (``n_envs`` = 20, drawn once from ``env_seed``): semi-major axis
``2.0 x U(0.85, 1.15)``, semi-minor 1.2, start x ``U(-0.4, 0.4)`` resting on the
ground, theta_0 = 0; from step ``T / 2`` on a piecewise-constant torque re-drawn
every 100 steps from ``U(-4 M g, 4 M g)``.

Loss = mean over environments of ``theta_err^2 + f_contact`` with
``theta_err = theta_target - theta_T`` (theta unwrapped: it is integrated, never
wrapped) and ``f_contact`` = sum over fingers of the smallest finger-object
signed distance (surface gap) at ``T``. Out-of-box coordinates are clipped; a
non-finite loss becomes ``diverged_loss`` with zero gradient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import pbd
from ._scan import checkpointed_scan
from .base import Task, register, subconfig
from .space import DesignSpace

__all__ = ["ManipulationConfig", "ManipulationTask", "ManipulationRollout"]

_PHYS = pbd.PBDConfig  # physics defaults live there, once

SPECS = {
    "manipulation_216": dict(nb=14, keyframes=4, mount_height=False, target=math.pi / 2),
    "manipulation_320": dict(nb=21, keyframes=5, mount_height=True, target=math.pi),
}


@dataclass(frozen=True)
class ManipulationConfig:
    """Configuration; defaults are the paper's (T, dt, damping, 20 environments).

    Memory of reverse mode: the state is stored every ``checkpoint_every``
    steps (``checkpoint_group > 1`` nests a second checkpoint level), and
    value-and-grad runs in sequential sub-batches of ``vg_sub_batch`` designs
    per device (about 35 MB per design at the defaults), so a batch of 500 fits
    in a few GB.
    """

    steps: int = 2400
    n_envs: int = 20
    env_seed: int = 0
    dt: float = _PHYS.dt
    damping: float = _PHYS.damping
    gravity: float = _PHYS.gravity
    radius: float = _PHYS.radius
    friction: float = _PHYS.friction
    buckling: float = _PHYS.buckling
    buckling_passes: int = _PHYS.buckling_passes
    wall: float = _PHYS.wall
    distal_blocks: int = _PHYS.distal_blocks
    object_mass: float = _PHYS.object_mass
    torque_scale: float = 4.0
    torque_every: int = 100
    clearance: float = 0.5
    kappa_max: float = 0.4
    checkpoint_every: int = 2
    checkpoint_group: int = 0
    vg_sub_batch: int = 25
    diverged_loss: float = 100.0
    batch_multiple: int = 1

    def physics(self) -> pbd.PBDConfig:
        return subconfig(self, pbd.PBDConfig)


class ManipulationRollout(NamedTuple):
    """Attributes: ``fingers`` ``(T, P, 2, E)``; ``centre`` ``(T, 2, E)``; ``theta``
    ``(T, E)``; ``torque`` ``(T, E)``; ``a``, ``b`` ``(E,)``; ``loss``; ``dt``."""

    fingers: np.ndarray
    centre: np.ndarray
    theta: np.ndarray
    torque: np.ndarray
    a: np.ndarray
    b: np.ndarray
    loss: float
    dt: float


class ManipulationTask(Task):
    """Two-finger ellipse rotation; see the module docstring."""

    def __init__(self, name: str, config: ManipulationConfig | None = None):
        spec = SPECS[name]
        self.name = name
        self.config = cfg = config or ManipulationConfig()
        if cfg.steps < 4 or cfg.n_envs < 1:
            raise ValueError("steps must be >= 4 and n_envs >= 1")
        if cfg.wall - cfg.radius < 5.85 + 0.55:
            raise ValueError(f"wall must be >= {5.85 + 0.55 + cfg.radius:.2f}: the box lets a finger reach |x| = 6.4")
        self.phys = cfg.physics()
        self.ladder = pbd.Ladder(spec["nb"])
        self.K = spec["keyframes"]
        self.mount_height = spec["mount_height"]
        self.theta_target = spec["target"]
        self.worst_loss = float(cfg.diverged_loss)
        self.batch_multiple = int(cfg.batch_multiple)
        self.vg_sub_batch = int(cfg.vg_sub_batch)
        self.space = self._space()
        self.keyframe_steps = np.array([(k + 1) * (cfg.steps // 2) / self.K for k in range(self.K)])
        self.torque_start = cfg.steps // 2
        self.upper = self.ladder.nb // 2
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
        km = self.config.kappa_max
        for f in range(2):
            for h, hname in enumerate(("upper", "lower")):
                for k in range(self.K):
                    lo.append(-km)
                    hi.append(km)
                    names.append(f"f{f}.kappa.{hname}[{k}]")
        morph = np.arange(len(lo)) < n_morph
        return DesignSpace(lo, hi, morph, names)

    def _envs(self):
        cfg = self.config
        rng = np.random.default_rng(cfg.env_seed)
        E = cfg.n_envs
        self.env_a = 2.0 * rng.uniform(0.85, 1.15, E)
        self.env_b = np.full(E, 1.2)
        self.env_x = rng.uniform(-0.4, 0.4, E)
        n_seg = max(1, -(-(cfg.steps - self.torque_start) // cfg.torque_every))
        tmax = cfg.torque_scale * self.phys.object_mass * abs(self.phys.gravity)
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

    def scene_and_state(self, X):
        """Scene and initial state for designs ``X`` ``(B, dim)``: trailing axis N = B x E."""
        cfg, lad = self.config, self.ladder
        bad = ~jnp.all(jnp.isfinite(X), axis=1)
        X = jnp.where(bad[:, None], 0.0, jnp.clip(X, -1.0, 1.0))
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
        area = 0.5 * pbd.cross2(p2[:, 0] - p1[:, 0], p2[:, 1] - p1[:, 1], p3[:, 0] - p1[:, 0], p3[:, 1] - p1[:, 1])
        W = jnp.concatenate([parts["w"][:, :1], parts["w"]], axis=1)
        wmean = 0.5 * (W[:, :-1] + W[:, 1:])
        E = cfg.n_envs
        rep = lambda a: jnp.repeat(a, E, axis=-1)  # design-major: n = b * E + e
        B = X.shape[0]
        tile = lambda a: jnp.tile(jnp.asarray(a, X.dtype), (B,))
        dtype = X.dtype
        scene = pbd.Scene(
            k=rep(k_sim), rest=rep(rest), l0=rep(parts["l0"]), w=rep(wmean), kappa=rep(parts["kappa"]),
            a=tile(self.env_a), b=tile(self.env_b),
            torque=jnp.tile(jnp.asarray(self.env_torque, dtype), (1, B)), rest_area=rep(area),
        )
        N = B * E
        obj = pbd.ObjectState(
            c=jnp.stack([tile(self.env_x), tile(self.env_b)]), theta=jnp.zeros(N, dtype),
            v=jnp.zeros((2, N), dtype), omega=jnp.zeros(N, dtype),
        )
        xN = rep(x0)
        state = pbd.PBDState(x=xN, v=jnp.zeros_like(xN), obj=obj)
        (scene, state) = jax.lax.optimization_barrier((scene, state))
        return scene, state, bad

    def _step(self, scene):
        kw = dict(keyframe_steps=self.keyframe_steps, upper=self.upper, torque_start=self.torque_start,
                  torque_every=self.config.torque_every)
        return lambda s, t: pbd.step(self.ladder, self.phys, scene, s, t, **kw)

    def env_losses(self, scene, state):
        """``(N,)`` per-environment ``theta_err^2 + f_contact``."""
        err = self.theta_target - state.obj.theta
        d, _ = pbd.ellipse_sdf(state.x, state.obj.c, state.obj.theta, scene.a, scene.b)
        n = self.ladder.n_particles // 2
        gap = d - self.phys.radius
        contact = jnp.min(gap[:n], axis=0) + jnp.min(gap[n:], axis=0)
        return err**2 + contact

    def _batch_loss(self, X):
        scene, state, bad = self.scene_and_state(X)
        cfg = self.config
        final = checkpointed_scan(self._step(scene), state, cfg.steps - 1, cfg.checkpoint_every, cfg.checkpoint_group)
        per_env = self.env_losses(scene, final).reshape(X.shape[0], cfg.n_envs)
        loss = jnp.mean(per_env, axis=1)
        ok = jnp.isfinite(loss) & ~bad
        return jnp.where(ok, jnp.where(ok, loss, 0.0), jnp.asarray(self.worst_loss, X.dtype))

    def rollout(self, x, every: int = 1) -> ManipulationRollout:
        """All environments of one design; frames every ``every`` steps."""
        x = jnp.asarray(x)
        if x.shape != (self.dim,):
            raise ValueError(f"{self.name}: design must have shape ({self.dim},); got {x.shape}")
        scene, state, _ = self.scene_and_state(x[None])
        step = self._step(scene)

        @partial(jax.jit, static_argnums=2)
        def run(s, t0, n):
            return jax.lax.fori_loop(0, n, lambda i, s: step(s, t0 + i), s)

        def torque(t):  # the torque acting at a frame's step
            return pbd.torque_at(scene.torque, t, self.torque_start, self.config.torque_every)

        frames_x, frames_c, frames_th, frames_tau = [state.x], [state.obj.c], [state.obj.theta], [torque(0)]
        t, n_trans = 0, self.config.steps - 1
        while t < n_trans:
            n = min(every, n_trans - t)
            state = run(state, t, n)
            t += n
            frames_x.append(state.x)
            frames_c.append(state.obj.c)
            frames_th.append(state.obj.theta)
            frames_tau.append(torque(t))
        loss = float(jnp.mean(self.env_losses(scene, state)))
        return ManipulationRollout(
            np.asarray(jnp.stack(frames_x)), np.asarray(jnp.stack(frames_c)), np.asarray(jnp.stack(frames_th)),
            np.asarray(jnp.stack(frames_tau)), self.env_a, self.env_b, loss, self.phys.dt * every,
        )


for _name in SPECS:
    register(_name, (lambda n: (lambda cfg: ManipulationTask(n, cfg)))(_name), ManipulationConfig)
