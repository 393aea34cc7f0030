"""Manipulation contacts: momentum, continuity at onset, the finger-finger contact,
wall friction, damping order and the curvature range (``docs/physics-manipulation.md``)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codescape import tasks
from codescape.physics import ladder, pbd

NAMES = ["manipulation_216", "manipulation_320"]


def _scene(name="manipulation_216", **cfg):
    t = tasks.make(name, n_envs=1, steps=10, **cfg)
    params, state, _ = t.to_params(jnp.zeros((1, t.dim)))  # float64 under the x64 fixture
    return t, params, state


def _on_top(params, state, xs, depth):
    """Points ``(len(xs), 2, 1)`` at ``x`` offsets on the ellipse's top, ``depth`` into the contact radius."""
    c = np.asarray(state.obj.c)[:, 0]
    a, b = float(params.a[0]), float(params.b[0])
    xs = np.asarray(xs, np.float64)
    ys = c[1] + b * np.sqrt(1 - (xs / a) ** 2)
    # move along the normal so that sdf = radius - depth (first-order sdf, exact on the surface)
    n = np.stack([xs / a**2, (ys - c[1]) / b**2], 1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    pts = np.stack([c[0] + xs, ys], 1) + (0.05 - np.asarray(depth))[:, None] * n
    return pts[:, :, None]


def _object_contact(t, params, state, pts, v_particles, v_obj, omega):
    """Put free particles at ``pts`` (predicted, moving at ``v_particles``), the object
    moving at ``v_obj``, ``omega``; project; return (before, after) of (P, L)."""
    dt, M = t.config.physics.dt, t.config.physics.object_mass
    inertia = M * (params.a**2 + params.b**2) / 4
    free = np.flatnonzero(~t.ladder.fixed())[: len(pts)]
    dtype = state.x.dtype
    p = state.x.at[free].set(jnp.asarray(pts, dtype))
    x_old = state.x.at[free].set(jnp.asarray(pts - np.asarray(v_particles)[:, :, None] * dt, dtype))
    o = state.obj
    c = o.c + jnp.asarray(v_obj, dtype)[:, None] * dt
    th = o.theta + omega * dt
    s = dataclasses.replace(state, x=x_old)
    p2, c2, th2 = pbd.project_object_contacts(t.model, t.config.physics, params, s, p, c, th)

    def momentum(pn, cn, thn):
        v = np.asarray((pn - x_old)[free, :, 0], np.float64) / dt
        V = np.asarray((cn - o.c)[:, 0], np.float64) / dt
        w = float((thn - o.theta)[0]) / dt
        # moments about the origin at the configuration where the impulses act (the prediction)
        lever = np.asarray(p[free, :, 0], np.float64)
        cl = np.asarray(c[:, 0], np.float64)
        P = v.sum(0) + M * V
        L = np.sum(lever[:, 0] * v[:, 1] - lever[:, 1] * v[:, 0]) + M * (cl[0] * V[1] - cl[1] * V[0]) \
            + float(inertia[0]) * w
        return P, L

    return momentum(p, c, th), momentum(p2, c2, th2), (c2 - c, th2 - th)


def test_object_contacts_conserve_momentum(x64):
    """Four particles landing on the moving ellipse (gravity plays no part in a projection):
    linear and angular momentum agree before and after to 1e-5 relative (float64: in
    float32 the velocities ``(x_new - x_old) / dt`` alone carry 1e-4 of round-off)."""
    t, params, state = _scene()
    pts = _on_top(params, state, [-0.9, -0.3, 0.2, 0.8], [2e-3, 4e-3, 1e-3, 3e-3])
    v = np.array([[0.3, -0.5], [0.1, -0.4], [-0.2, -0.6], [0.4, -0.3]])
    (P0, L0), (P1, L1), (dc, dth) = _object_contact(t, params, state, pts, v, [0.1, 0.2], 0.3)
    assert float(jnp.abs(dc).max()) > 1e-5 and float(jnp.abs(dth).max()) > 1e-6  # the contacts act
    scale = np.abs(P0).max() + 4 * np.abs(v).max()
    np.testing.assert_allclose(P1, P0, atol=1e-5 * scale)
    assert abs(L1 - L0) <= 1e-5 * (abs(L0) + scale)


def test_resting_contact_does_not_jolt_when_one_more_particle_touches(x64):
    t, params, state = _scene()
    base = _on_top(params, state, [-0.6, 0.0, 0.6], [3e-3, 3e-3, 3e-3])
    still = np.zeros((4, 2))
    out = []
    for depth in (-1e-6, 1e-6):  # the fourth particle just outside, just inside
        pts = np.concatenate([base, _on_top(params, state, [0.3], [depth])])
        out.append(_object_contact(t, params, state, pts, still, [0.0, 0.0], 0.0)[2])
    (dc0, dth0), (dc1, dth1) = out
    assert float(jnp.abs(dc0).max()) > 1e-4
    assert float(jnp.abs(dc1 - dc0).max()) <= 1e-3 * float(jnp.abs(dc0).max())
    assert abs(float(dth1[0] - dth0[0])) <= 1e-3 * float(jnp.abs(dc0).max())


class _FreeLadder(ladder.Ladder):
    """Every particle free (no mount), so a projection's momentum can be totalled."""

    def fixed(self):
        return np.zeros(self.n_particles, bool)


def test_finger_contact_conserves_linear_momentum_and_pushes_apart(x64):
    t, params, state = _scene()
    lad = _FreeLadder(t.ladder.nb)
    model = dataclasses.replace(t.model, ladder=lad)
    x = np.array(state.x, np.float64)
    right = np.arange(lad.n_particles // 2, lad.n_particles)
    gap = x[right, 0].min() - x[: lad.n_particles // 2, 0].max()
    x[right, 0] -= gap - 0.03  # the facing sides 0.03 apart: inside the contact radius
    x[right, 1] -= 1.0
    p = jnp.asarray(x)
    rng = np.random.default_rng(0)
    x_old = p - jnp.asarray(rng.normal(0, 1e-3, x.shape))  # some slip, for friction
    s = dataclasses.replace(state, x=x_old)
    p2 = pbd.project_finger_contacts(model, t.config.physics, s, p)
    dp = np.asarray(p2 - p, np.float64)[..., 0]
    assert np.abs(dp).max() > 1e-3
    np.testing.assert_allclose(dp.sum(0), 0.0, atol=1e-6 * np.abs(dp).sum())
    # the left finger moved left, the right one right
    assert dp[: lad.n_particles // 2, 0].sum() < 0 < dp[right, 0].sum()


def _inside_other_finger(t, fingers):
    """Count of (frame, particle, environment) of one finger inside a block of the other."""
    lad, count = t.ladder, 0
    for f in (0, 1):
        o = 1 - f
        pa = fingers[:, [lad.pid(f, r, s) for r in range(1, lad.nb + 1) for s in (0, 1)]]
        for b in range(lad.nb):
            quad = [lad.pid(o, b, 0), lad.pid(o, b + 1, 0), lad.pid(o, b + 1, 1), lad.pid(o, b, 1)]
            inside = True
            for k in range(4):
                v0, v1 = fingers[:, quad[k]][:, None], fingers[:, quad[(k + 1) % 4]][:, None]
                e, d = v1 - v0, pa - v0
                inside = inside & ((e[:, :, 0] * d[:, :, 1] - e[:, :, 1] * d[:, :, 0]) > 0)
            count += int(np.sum(inside))
    return count


@pytest.mark.parametrize("name", [pytest.param(NAMES[0], marks=pytest.mark.slow), *NAMES[1:]])
def test_no_particle_inside_the_other_finger(name, rng):
    t = tasks.make(name, n_envs=2, steps=600)
    X = [rng.uniform(-1, 1, t.dim) for _ in range(20)] + [np.sign(rng.uniform(-1, 1, t.dim)) for _ in range(20)]
    X.append(np.where(t.space.control, 1.0, 0.0))  # fully curled: the fingers press on each other
    bad = [i for i, x in enumerate(X) if _inside_other_finger(t, t.rollout(x).fingers)]
    assert not bad, bad


def _final_x(t, x, v):
    def run(x):
        params, state, _ = t.to_params(x[None])
        return pbd.simulate(t.model, t.config.physics, params, state, t.config.steps - 1, 0).x

    return float(jnp.linalg.norm(jax.jvp(run, (x,), (v,))[1]))


@pytest.mark.parametrize("name", [pytest.param(NAMES[0], marks=pytest.mark.slow), *NAMES[1:]])
def test_fully_curled_design_does_not_amplify(name, rng):
    """The review's case: all curvatures at +max, the fingers pressed together; a perturbation
    of the design moves the final state no more than 10x as far as without finger contact."""
    t = tasks.make(name, n_envs=1, steps=600)
    off = tasks.make(name, n_envs=1, steps=600, finger_contact="none")
    curl = jnp.asarray(np.where(t.space.control, 1.0, 0.0), jnp.float32)
    v = rng.normal(size=t.dim)
    v = jnp.asarray(v / np.linalg.norm(v), jnp.float32)
    assert _final_x(t, curl, v) <= 10 * _final_x(off, curl, v)


@pytest.mark.parametrize("name", [pytest.param(NAMES[0], marks=pytest.mark.slow), *NAMES[1:]])
def test_fully_curled_design_has_no_outsized_gradient_or_jump(name, rng):
    """The review's case, through the loss: one batch (one compilation) of the curled design, 5
    random ones, and a scan of the left finger's position at spacing 1e-4."""
    t = tasks.make(name, n_envs=1, steps=600)
    curl = jnp.asarray(np.where(t.space.control, 1.0, 0.0), jnp.float32)
    rng.normal(size=t.dim)  # the direction of the test above: the same random designs follow
    j = t.space.names.index("f0.d")
    S = np.repeat(np.asarray(curl)[None], 25, 0)
    S[:, j] = np.arange(-12, 13) * 1e-4
    X = np.concatenate([np.asarray(curl)[None], rng.uniform(-1, 1, (5, t.dim)), S])
    L, G = t.batch_value_and_grad(jnp.asarray(X, jnp.float32))
    norms = np.linalg.norm(np.asarray(G[:6]), axis=1)
    assert norms[0] <= 100 * np.median(norms[1:])
    steps = np.abs(np.diff(np.asarray(L[6:])))  # no jump above 10x the scan's mean step
    assert steps.max() <= 10 * steps.mean()


@pytest.mark.parametrize("name", NAMES)
def test_fingers_can_curl_90_degrees_either_way_at_every_block_length(name):
    t = tasks.make(name, n_envs=1, steps=10)
    kappa = t.space.upper[t.space.names.index("f0.kappa.upper[0]")]
    assert -t.space.lower[t.space.names.index("f0.kappa.upper[0]")] == kappa == t.kappa_max
    l0_min = t.space.lower[t.space.names.index("f0.l0[0]")]
    assert kappa * t.ladder.nb * l0_min >= np.pi / 2  # the rest shape's tip angle at the shortest blocks


def test_wall_friction_and_damping_order():
    t, params, state = _scene(gravity=0.0)
    cfg = t.config.physics
    i = int(np.flatnonzero(~t.ladder.fixed())[0])
    # a particle driven into the right wall while sliding down it: friction takes its y motion
    x = state.x.at[i].set(jnp.asarray([[cfg.wall - 0.06], [3.0]], jnp.float32))
    p = x.at[i].set(jnp.asarray([[cfg.wall - 0.04], [2.99]], jnp.float32))
    out = pbd.project_particle_environment(t.model, cfg, dataclasses.replace(state, x=x), p)
    assert float(out[i, 0, 0]) == pytest.approx(cfg.wall - cfg.radius)
    assert float(out[i, 1, 0]) == pytest.approx(2.99 + cfg.friction * 0.01, abs=1e-6)  # slip reduced by mu x depth
    # damping after the update: v <- gamma (v + dt a) for the object
    obj = dataclasses.replace(state.obj, v=jnp.ones_like(state.obj.v))
    t2, params2, _ = _scene(gravity=-2.0)
    c, _ = pbd.predict_object(t2.model, t2.config.physics, params2, obj, 0)
    dt, g = cfg.dt, -2.0
    np.testing.assert_allclose(np.asarray((c - obj.c) / dt)[:, 0], [cfg.damping, cfg.damping * (1 + dt * g)],
                               rtol=1e-5)


def test_finger_contact_choice_is_checked():
    with pytest.raises(ValueError, match="surface"):
        tasks.make("manipulation_216", finger_contact="points")


@pytest.mark.slow
def test_finger_contact_is_the_same_on_the_whole_batch_and_on_the_near_samples(x64):
    """The pass runs on the whole batch as one chunk (``contact_compact=0``) or on the near
    samples gathered into chunks, empty chunks skipped; per sample the result is the same."""
    name = "manipulation_320"
    out = {}
    for cc in (0.0, 1 / 16):
        t = tasks.make(name, n_envs=1, steps=600, contact_compact=cc)
        X = np.concatenate([np.where(t.space.control, 1.0, 0.0)[None],
                            np.random.default_rng(0).uniform(-1, 1, (3, t.dim))])  # the same designs for both
        params, state, _ = t.to_params(jnp.asarray(X))
        cfg, half = t.config.physics, t.ladder.n_particles // 2

        def body(s, i):
            return pbd.step(t.model, cfg, params, s, i), jnp.sum(pbd.fingers_near(cfg, s.x, half))

        out[cc], n_near = jax.jit(lambda s: jax.lax.scan(body, s, jnp.arange(599)))(state)
    n_near = np.asarray(n_near)
    assert np.any(n_near == 0) and np.any(n_near == 1)  # steps with no chunk to correct, and with one (of 4)
    for a, b in zip(jax.tree.leaves(out[0.0]), jax.tree.leaves(out[1 / 16])):
        np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=0, atol=1e-10)


@pytest.mark.slow
def test_skipping_inactive_projections_changes_no_number(x64, rng):
    """``skip_inactive`` skips the object contacts and the buckling passes in steps where
    none of their constraints acts on the batch: the same losses and gradients, and the
    run below takes both branches of both."""
    name, steps = "manipulation_216", 200
    t = tasks.make(name, n_envs=1, steps=steps)
    off = tasks.make(name, n_envs=1, steps=steps, skip_inactive=False)
    left = np.zeros(t.dim)
    left[np.flatnonzero(t.space.control)[:8]] = 1.0  # the left finger curls onto the object
    X = jnp.asarray(np.stack([left, np.sign(rng.uniform(-1, 1, t.dim))]))  # a corner design buckles
    params, state, _ = t.to_params(X)
    cfg = t.config.physics
    _, active = jax.jit(lambda s: jax.lax.scan(lambda s, i: pbd.step_activity(t.model, cfg, params, s, i), s,
                                               jnp.arange(steps - 1)))(state)
    for k, a in active.items():
        assert 0.2 < float(np.mean(a)) < 0.8, k  # skipped in some steps, run in others
    (L, G), (L0, G0) = t.batch_value_and_grad(X), off.batch_value_and_grad(X)
    np.testing.assert_allclose(np.asarray(L), np.asarray(L0), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(G), np.asarray(G0), rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(G0))))
    with pytest.raises(ValueError, match="skip_margin"):
        tasks.make(name, skip_margin=-1.0)
