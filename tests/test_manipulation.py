"""Manipulation tasks: layout, initial clearance, PBD invariants, gradients, angle unwrapping."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codescape import tasks
from codescape.tasks.base import CustomTask
from codescape.physics import ladder

from conftest import GROUPS, TOL

def _frames(t, every):
    """The frame count that records every ``every`` steps."""
    return (t.config.steps - 1) // every


sdf_t = jax.vmap(ladder.ellipse_sdf, in_axes=(0, 0, 0, None, None))


@pytest.mark.parametrize("name, dim, morph, ctrl, nb", [("manipulation_216", 216, 200, 16, 14),
                                                       ("manipulation_320", 320, 300, 20, 21)])
def test_dims_and_groups(name, dim, morph, ctrl, nb):
    t = tasks.make(name, n_envs=2, steps=10)
    assert (t.dim, t.space.n_morphology, t.space.n_control) == (dim, morph, ctrl)
    assert t.ladder.nb == nb and t.ladder.springs_per_finger == 5 * nb + 1
    assert t.space.morphology[:morph].all() and not t.space.morphology[morph:].any()
    assert t.space.names[0] == "f0.k[0:rung]" and t.space.names[-1].startswith("f1.kappa.lower")


@pytest.mark.parametrize("name", ["manipulation_216", "manipulation_320"])
def test_no_contact_at_start_even_at_box_corners(name, rng):
    t = tasks.make(name, n_envs=20, steps=10)
    X = np.sign(rng.uniform(-1, 1, (64, t.dim)))
    X = np.concatenate([X, -np.ones((1, t.dim)), np.ones((1, t.dim))])
    scene, state, _ = t.to_params(jnp.asarray(X, jnp.float32))
    d, _ = ladder.ellipse_sdf(state.x, state.obj.c, state.obj.theta, scene.a, scene.b)
    r = t.config.physics.radius
    assert float(d.min()) > r
    assert float(state.x[:, 1].min()) > r
    assert float(jnp.abs(state.x[:, 0]).max()) < t.config.physics.wall - r
    # the object rests on the ground
    np.testing.assert_allclose(np.asarray(state.obj.c[1]), np.asarray(scene.b), rtol=1e-6)


class _SubBatched(CustomTask):
    """A nonlinear custom task whose loss and value-and-grad run in sub-batches of ``sb`` designs."""

    def __init__(self, sb: int):
        n = 12
        super().__init__(lambda x: jnp.sum(jnp.sin(3 * x) * x**2) + jnp.prod(jnp.cos(x)),
                         tasks.DesignSpace(-np.ones(n), np.ones(n), np.arange(n) < 6))
        self.vg_sub_batch = sb
        self.loss_sub_batch = sb


def test_sub_batched_loss_and_value_and_grad_equal_one_batch(rng):
    """``vg_sub_batch`` and ``loss_sub_batch`` (manipulation's defaults: 10 designs) run
    the batched paths in sequential sub-batches, the last one padded: the same numbers
    as one batch. The path is the task base class's; manipulation's losses and gradients
    of random designs are checked finite in ``test_registry.py`` and held fixed in
    ``test_golden.py``."""
    X = jnp.asarray(rng.uniform(-1, 1, (13, 12)), jnp.float32)  # 5 + 5 + 3 (padded)
    whole, parts = _SubBatched(0), _SubBatched(5)
    for a, b in zip(whole.batch_value_and_grad(X), parts.batch_value_and_grad(X)):
        assert b.shape == a.shape
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-6, atol=1e-6)
    a, b = whole.batch_loss(X), parts.batch_loss(X)
    assert b.shape == a.shape == (13,)
    np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="loss_sub_batch"):
        tasks.make("manipulation_216", loss_sub_batch=-1)


@pytest.mark.xdist_group(GROUPS["manipulation_216"])
def test_gradients_match_finite_differences(x64, rng):
    """Central differences in float64, all in one batch of 16 designs on the task's small
    settings (the golden test's value-and-grad program)."""
    t = tasks.make("manipulation_216", steps=60, n_envs=2)
    rtol, atol = TOL["fd"]
    h = 1e-6
    x = rng.uniform(-0.8, 0.8, t.dim)
    u = rng.normal(size=t.dim)
    dirs = [np.eye(t.dim)[i] for i in (0, 80, 98, 99, 200, 207)] + [u]  # k, l0/w, d, control; a random one
    X = np.stack([x] + [x + s * h * e for e in dirs for s in (1, -1)] + [x])  # 16 rows
    L, G = t.batch_value_and_grad(jnp.asarray(X))
    L, grad = np.asarray(L), np.asarray(G[0])
    assert np.abs(grad).max() > 0
    for k, e in enumerate(dirs):
        fd = (L[1 + 2 * k] - L[2 + 2 * k]) / (2 * h)
        assert abs(grad @ e - fd) <= rtol * abs(fd) + atol, (k, float(grad @ e), float(fd))


def _areas(t, fingers):
    tri = t.ladder.triangles()
    p1, p2, p3 = fingers[:, tri[:, 0]], fingers[:, tri[:, 1]], fingers[:, tri[:, 2]]
    return 0.5 * ((p2[..., 0, :] - p1[..., 0, :]) * (p3[..., 1, :] - p1[..., 1, :])
                  - (p2[..., 1, :] - p1[..., 1, :]) * (p3[..., 0, :] - p1[..., 0, :]))


@pytest.fixture(scope="module")
def curl_task():
    return tasks.make("manipulation_216", n_envs=2, steps=1000, torque_scale=0.0)


def test_projection_keeps_particles_out_and_blocks_positive(curl_task, rng):
    t = curl_task
    ctrl = np.flatnonzero(t.space.control)
    for x in (np.where(t.space.control, 1.0, 0.0), rng.uniform(-1, 1, t.dim)):
        ro = t.rollout(x, frames=_frames(t, 10))
        d, _ = sdf_t(jnp.asarray(ro.fingers), jnp.asarray(ro.centre), jnp.asarray(ro.theta),
                     jnp.asarray(ro.a), jnp.asarray(ro.b))
        assert float(d.min()) > t.config.physics.radius - 2e-3  # never inside the object, at most 2e-3 into the radius
        assert ro.fingers[..., 1, :].min() >= t.config.physics.radius - 1e-6
        area = _areas(t, ro.fingers)
        assert np.all(area / area[:1] > 0.1)
    assert len(ctrl) == 16


def test_object_at_rest_stays_at_rest(curl_task):
    ro = curl_task.rollout(np.zeros(curl_task.dim), frames=_frames(curl_task, 100))
    np.testing.assert_allclose(ro.centre, np.broadcast_to(ro.centre[:1], ro.centre.shape), atol=1e-6)
    np.testing.assert_allclose(ro.theta, 0.0, atol=1e-6)


def test_left_finger_curl_turns_object_clockwise(curl_task):
    t = curl_task
    x = np.zeros(t.dim)
    x[np.flatnonzero(t.space.control)[:8]] = 1.0  # left finger, both halves, curled in
    ro = t.rollout(x, frames=_frames(t, 100))
    # its tip sweeps up the object's left side: the left end rises, theta < 0 (clockwise)
    assert np.all(ro.theta[-1] < -0.1)


@pytest.mark.parametrize("name", ["manipulation_216", "manipulation_320"])
def test_stiffness_within_stability_bound(name):
    t = tasks.make(name, n_envs=1, steps=10)
    k_max = t.space.upper[t.space.names.index("f0.k[1:side0]")]
    assert k_max * t.config.physics.dt**2 / 1.0 < 0.5  # every spring alone: k dt^2 / m well below 1
    # the whole ladder at the stiffest corner: omega_max^2 dt^2 < 4 (explicit Euler limit)
    X = jnp.asarray(np.where(t.space.morphology, 1.0, 0.0)[None], jnp.float32).at[0].set(
        jnp.where(jnp.asarray(["k[" in n for n in t.space.names]), 1.0, -1.0))
    scene, state, _ = t.to_params(X)
    a, b = t.ladder.sim_endpoints()
    x0 = np.asarray(state.x[..., 0], np.float64)
    k = np.asarray(scene.k[:, 0], np.float64)
    P = t.ladder.n_particles
    K = np.zeros((2 * P, 2 * P))
    for s in range(len(a)):
        u = x0[a[s]] - x0[b[s]]
        u /= np.linalg.norm(u)
        blk = k[s] * np.outer(u, u)
        for i, j, sg in ((a[s], a[s], 1), (b[s], b[s], 1), (a[s], b[s], -1), (b[s], a[s], -1)):
            K[2 * i : 2 * i + 2, 2 * j : 2 * j + 2] += sg * blk
    free = np.repeat(~t.ladder.fixed(), 2)
    lam = np.linalg.eigvalsh(K[np.ix_(free, free)]).max()
    assert lam * t.config.physics.dt**2 < 4.0


def test_half_turn_reads_as_pi():
    for name, target in (("manipulation_216", np.pi / 2), ("manipulation_320", np.pi)):
        t = tasks.make(name, n_envs=1, steps=10)
        scene, state, _ = t.to_params(jnp.zeros((1, t.dim)))
        for theta in (np.pi, -np.pi, 2 * np.pi):
            obj = dataclasses.replace(state.obj, theta=jnp.full_like(state.obj.theta, theta))
            s = dataclasses.replace(state, obj=obj)
            contact = float(t.env_losses(scene, state)[0] - (target - 0.0) ** 2)
            got = float(t.env_losses(scene, s)[0]) - contact
            assert got == pytest.approx((target - theta) ** 2, rel=1e-5, abs=1e-4)
    # and the simulated angle is integrated, never wrapped: a spun-up object passes pi
    t = tasks.make("manipulation_320", n_envs=4, steps=600, torque_scale=60.0, torque_every=1000)
    ro = t.rollout(np.zeros(t.dim), frames=_frames(t, 5))
    assert np.abs(ro.theta[-1]).max() > np.pi
    assert np.all(np.abs(np.diff(ro.theta, axis=0)) < 1.0)  # no 2 pi jumps


# Optimisers, region sampling and rendering on both manipulation tasks run end to end in the
# smoke study (tests/test_study.py), which runs every algorithm on every task.


def _reference_springs(lad, k, target, x):
    """Spring forces by explicit endpoint indices and a scatter-add (the textbook form)."""
    a, b = lad.sim_endpoints()
    d = x[a] - x[b]
    length = jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) + 1e-6
    f = (k * (length - target) / length)[:, None] * d
    return jax.ops.segment_sum(jnp.concatenate([-f, f]), np.concatenate([a, b]), num_segments=lad.n_particles)


def _reference_buckling(lad, cfg, rest_area, p):
    """The buckling projection over explicit triangle indices and a scatter-add."""
    free = (~lad.fixed()).astype(p.dtype)
    tri = lad.triangles()
    w = [free[tri[:, j]][:, None] for j in range(3)]
    sgn = jnp.sign(rest_area)
    for _ in range(cfg.buckling_passes):
        v = [p[tri[:, j]] for j in range(3)]
        area = 0.5 * ladder.cross2(*(v[1] - v[0]).transpose(1, 0, 2), *(v[2] - v[0]).transpose(1, 0, 2))
        C = sgn * area - cfg.buckling * jnp.abs(rest_area)
        g = [0.5 * jnp.stack([v[(j + 1) % 3][:, 1] - v[(j + 2) % 3][:, 1],
                              v[(j + 2) % 3][:, 0] - v[(j + 1) % 3][:, 0]], axis=1) * sgn[:, None] for j in range(3)]
        denom = sum(wj * jnp.sum(gj**2, axis=1) for wj, gj in zip(w, g)) + 1e-12
        lam = jnp.where(C < 0, -C / denom, 0.0)
        corr = jnp.concatenate([(wj * lam)[:, None] * gj for wj, gj in zip(w, g)])
        p = p + jax.ops.segment_sum(corr, tri.T.reshape(-1), num_segments=lad.n_particles)
    return p


@pytest.mark.parametrize("nb", [1, 14, 21])
def test_structured_springs_and_buckling_equal_the_indexed_forms(x64, nb, rng):
    """The engine computes spring forces and the buckling projection from the ladder's
    regular structure (shifted rung rows, padding); the indexed forms give the same."""
    from codescape.physics import pbd
    lad, N = ladder.Ladder(nb=nb), 3
    x = jnp.asarray(rng.normal(size=(lad.n_particles, 2, N)))
    k, target = (jnp.asarray(rng.uniform(lo, 2, (lad.n_springs, N))) for lo in (1.0, 0.3))
    np.testing.assert_allclose(pbd.spring_forces(lad, k, target, x), _reference_springs(lad, k, target, x),
                               rtol=1e-12, atol=1e-12)
    cfg = pbd.Config()
    rest_area = jnp.asarray(rng.normal(size=(4 * nb, N)))
    model = pbd.Model(ladder=lad, keyframe_steps=np.array([1]), upper=1, torque_start=0, torque_every=1)
    got = pbd.project_buckling(model, cfg, pbd.Params(*([None] * 8), rest_area=rest_area), x)
    want = _reference_buckling(lad, cfg, rest_area, x)
    assert float(jnp.abs(want - x).max()) > 0.1  # the projection acts
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_buckling_tangent_rule_equals_the_derivative_of_the_indexed_form(x64, rng):
    """The buckling triangle's hand-written tangent rule (``physics.buckling.triangle_correction``)
    gives the derivatives that JAX takes of the indexed form: forward mode and reverse
    mode, with respect to the positions and the rest areas (the floor), float64."""
    from codescape.physics import pbd
    lad, N = ladder.Ladder(nb=5), 3
    x = jnp.asarray(rng.normal(size=(lad.n_particles, 2, N)))
    rest_area = jnp.asarray(rng.normal(size=(4 * lad.nb, N)))
    cfg = pbd.Config()
    model = pbd.Model(ladder=lad, keyframe_steps=np.array([1]), upper=1, torque_start=0, torque_every=1)
    got = lambda x, a: pbd.project_buckling(model, cfg, pbd.Params(*([None] * 8), rest_area=a), x)
    want = lambda x, a: _reference_buckling(lad, cfg, a, x)
    tx, ta = jnp.asarray(rng.normal(size=x.shape)), jnp.asarray(rng.normal(size=rest_area.shape))
    (_, jg), (_, jw) = jax.jvp(got, (x, rest_area), (tx, ta)), jax.jvp(want, (x, rest_area), (tx, ta))
    assert float(jnp.abs(jw - tx).max()) > 0.1  # the projection's derivative is not the identity
    np.testing.assert_allclose(jg, jw, rtol=1e-10, atol=1e-10)
    ct = jnp.asarray(rng.normal(size=x.shape))
    for vg, vw in zip(jax.vjp(got, x, rest_area)[1](ct), jax.vjp(want, x, rest_area)[1](ct)):
        np.testing.assert_allclose(vg, vw, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", ["manipulation_216", "manipulation_320"])
def test_refined_keeps_the_instants_of_the_schedules_and_the_environments(name):
    """A refined configuration simulates the same span of time: the keyframes, the first torque and
    every torque segment fall at the same instants, and the environments' torques are the same."""
    small = tasks.make(name).info.small
    coarse = tasks.make(name, **small)
    r = tasks.refined(name, 4, **small)
    assert r["steps"] == (small["steps"] - 1) * 4 + 1 and r["refinement"] == 4 and r["torque_every"] == 400
    assert r["damping"] ** 4 == pytest.approx(coarse.config.physics.damping)
    fine = tasks.make(name, **r)
    dt, dt4 = coarse.config.physics.dt, fine.config.physics.dt
    assert dt4 == pytest.approx(dt / 4) and (fine.config.steps - 1) * dt4 == pytest.approx((small["steps"] - 1) * dt)
    np.testing.assert_allclose(fine.model.keyframe_steps * dt4, coarse.model.keyframe_steps * dt)
    assert fine.model.torque_start * dt4 == pytest.approx(coarse.model.torque_start * dt)
    assert fine.model.torque_every * dt4 == pytest.approx(coarse.model.torque_every * dt)
    np.testing.assert_array_equal(fine.env_torque, coarse.env_torque)
    assert tasks.make(name).model.torque_start == 1200  # the paper's horizon: half of T = 2400, unrefined
    assert tasks.refined(name, 2, **r)["refinement"] == 8  # a refinement of a refinement
    with pytest.raises(ValueError, match="refinement must be >= 1 and divide steps - 1"):
        tasks.make(name, steps=60, refinement=2)

