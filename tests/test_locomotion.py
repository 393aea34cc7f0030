"""Locomotion tasks: layout, physics invariants, gradients, batching, bad input."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codescape import tasks
from codescape.physics import mass_spring as ms
from codescape.tasks.locomotion import ROBOT_CELLS, lattice_robot

from conftest import TOL, assert_close, assert_grad_close

SHORT = 150  # steps: includes ground contact from the first step on


@pytest.mark.parametrize(
    "name, dim, morph, ctrl, nodes, springs, acts",
    [("locomotion_84", 84, 72, 12, 16, 36, 4), ("locomotion_155", 155, 122, 33, 26, 61, 11)],
)
def test_dims_and_groups(name, dim, morph, ctrl, nodes, springs, acts):
    t = tasks.make(name)
    r = t.robot
    assert t.dim == dim and t.space.n_morphology == morph and t.space.n_control == ctrl
    assert (r.n_nodes, r.n_springs, r.n_actuators) == (nodes, springs, acts)
    assert springs == nodes + 3 * len(ROBOT_CELLS[name]) - 1
    np.testing.assert_allclose(r.points[0], [0.2, 0.1])
    # layout: [l0 x S, k x S, A x na, omega x na, phi x na]; morphology first
    assert t.space.morphology[: 2 * springs].all() and not t.space.morphology[2 * springs :].any()
    S, na = springs, acts
    np.testing.assert_allclose(t.space.lower[:S], 0.8 * r.rest_length)
    np.testing.assert_allclose(t.space.upper[:S], 1.2 * r.rest_length)
    np.testing.assert_allclose(t.space.lower[S : 2 * S], 0.4 * 3e4)
    np.testing.assert_allclose(t.space.upper[S : 2 * S], 1.6 * 3e4)
    np.testing.assert_allclose(t.space.upper[2 * S :], np.repeat([0.45, 2.0, math.pi], na))
    np.testing.assert_allclose(t.space.lower[2 * S :], -np.repeat([0.45, 2.0, math.pi], na))
    assert t.space.names[0] == "l0[0]" and t.space.names[S] == "k[0]" and t.space.names[2 * S].startswith("A[0")
    assert set(np.round(r.rest_length, 4)) == {0.05, 0.0707}


def test_locomotion_84_creation_order():
    r = tasks.make("locomotion_84").robot
    want = [(0, 1), (2, 3), (0, 2), (0, 3), (1, 2), (1, 3),  # cell (2,0)
            (4, 5), (6, 7), (4, 6), (4, 7), (5, 6), (5, 7),  # cell (0,0)
            (5, 8), (7, 9), (5, 9), (8, 7), (8, 9)]  # cell (0,1)*: a-c existed
    assert list(zip(r.a[:17].tolist(), r.b[:17].tolist())) == want
    np.testing.assert_allclose(r.points[:4], [[0.2, 0.1], [0.2, 0.15], [0.25, 0.1], [0.25, 0.15]])
    assert r.actuator_springs[:2].tolist() == [12, 13]
    assert len(r.actuator_springs) == 4


def test_locomotion_155_first_cell_actuated():
    r = tasks.make("locomotion_155").robot
    assert r.actuator_springs[:2].tolist() == [0, 1]


def test_lattice_reuses_existing_edge_as_passive():
    # the second cell's left vertical is the first cell's right one: stays passive
    r = lattice_robot([(0, 0, 0), (1, 0, 1)])
    assert r.n_actuators == 1 and r.n_nodes == 6 and r.n_springs == 11


def test_gradients_match_finite_differences(x64, rng):
    t = tasks.make("locomotion_84", steps=SHORT)
    g = jax.jit(jax.value_and_grad(t.loss))
    f = jax.jit(t.loss)
    rtol, atol = TOL["fd"]
    h = 1e-6
    for _ in range(3):
        x = jnp.asarray(rng.uniform(-0.9, 0.9, t.dim))
        val, grad = g(x)
        assert np.isfinite(float(val))
        for _ in range(4):
            u = rng.normal(size=t.dim)
            u /= np.linalg.norm(u)
            fd = (f(x + h * u) - f(x - h * u)) / (2 * h)
            ad = float(jnp.dot(grad, u))
            assert abs(ad - float(fd)) <= rtol * abs(float(fd)) + atol, (ad, float(fd))
        # and a few coordinates directly (morphology and control)
        for i in (0, 40, 72, 80):
            e = np.zeros(t.dim)
            e[i] = 1
            fd = (f(x + h * e) - f(x - h * e)) / (2 * h)
            assert abs(float(grad[i]) - float(fd)) <= rtol * abs(float(fd)) + atol


def test_ground_contact_happens_and_no_penetration(rng):
    t = tasks.make("locomotion_84", steps=600)
    for _ in range(4):
        ro = t.rollout(rng.uniform(-1, 1, t.dim))
        y = ro.positions[..., 1]
        assert y.min() >= t.config.physics.ground - 1e-6
        assert np.any(np.abs(y - t.config.physics.ground) < 1e-6)  # masses do rest on the ground


def _energy(robot, x, v, l0, k, eps=1e-4):
    """Kinetic + spring energy. The force k (r + eps - l0) d / (r + eps), r = |d|,
    is central, so conservative, with potential k (r^2/2 - l0 (r - eps ln(r + eps)))."""
    d = x[robot.a] - x[robot.b]
    r = jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    pot = k * (0.5 * r**2 - l0 * (r - eps * jnp.log(r + eps)))
    pot0 = k * (0.5 * (l0 - eps) ** 2 - l0 * ((l0 - eps) - eps * jnp.log(l0)))  # its minimum
    return 0.5 * jnp.sum(v**2 * robot.mass[:, None, None], axis=(0, 1)) + jnp.sum(pot - pot0, axis=0)


def test_free_springs_conserve_energy(x64):
    robot = lattice_robot(ROBOT_CELLS["locomotion_84"])
    robot = ms.Model(robot.points, robot.a, robot.b, robot.rest_length, robot.stiffness,
                     np.zeros_like(robot.actuated), robot.mass)
    cfg = ms.Config(dt=2e-5, damping=1.0, gravity=0.0, contact=False)
    S = robot.n_springs
    scale = np.linspace(0.85, 1.15, S)[:, None]  # pre-strained: rest lengths differ from the lattice
    design = ms.Params(jnp.asarray(robot.rest_length[:, None] * scale), jnp.full((S, 1), 3e4),
                       jnp.zeros((0, 1)), jnp.zeros((0, 1)), jnp.zeros((0, 1)))
    state = ms.init(robot, 1, jnp.float64)
    e0 = float(_energy(robot, state.x, state.v, design.l0, design.k)[0])
    step = jax.jit(lambda s, t: ms.step(robot, cfg, design, s, t))
    energies = []
    for t in range(1000):
        state = step(state, t)
        energies.append(float(_energy(robot, state.x, state.v, design.l0, design.k)[0]))
    assert e0 > 1.0  # there is energy to conserve
    assert max(abs(e - e0) for e in energies) / e0 < 0.01
    assert not bool(state.diverged[0])


def test_refined_keeps_the_span_of_time_and_the_damping_per_second():
    assert tasks.refined("locomotion_84", 1, steps=100) == {"steps": 100, "dt": 0.004, "damping": 0.96}
    r = tasks.refined("locomotion_155", 4, steps=100, **{"physics.dt": 0.002}, contact=False)
    assert r["steps"] == 397 and r["dt"] == 0.0005 and r["contact"] is False and "physics.dt" not in r
    assert (r["steps"] - 1) * r["dt"] == pytest.approx(99 * 0.002)
    assert r["damping"] ** 4 == pytest.approx(0.96)  # four refined steps damp as one
    assert tasks.refinable() == ["locomotion_155", "locomotion_84", "manipulation_216", "manipulation_320"]
    for bad, says in ((("locomotion_84", 0), "a whole number >= 1"), (("locomotion_84", 1.5), "a whole number >= 1")):
        with pytest.raises(ValueError, match=says):
            tasks.refined(*bad)


def test_a_task_without_a_refinement_is_named_with_those_that_have_one(monkeypatch):
    import dataclasses

    from codescape.tasks import registry

    @dataclasses.dataclass(frozen=True)
    class Plain:
        steps: int = 10

    monkeypatch.setitem(registry._REGISTRY, "plain", (lambda cfg: None, Plain))
    assert "plain" not in tasks.refinable()
    with pytest.raises(ValueError, match="task 'plain' has no time-step refinement; tasks with one: locomotion_155, "
                                         "locomotion_84, manipulation_216, manipulation_320"):
        tasks.refined("plain", 2)


def test_a_refined_fall_converges_at_first_order(x64):
    """Without contact the robot falls under gravity and damping; halving the step twice
    should halve the error (semi-implicit Euler), which holds only if the damping per
    second is kept."""
    ys = []
    for f in (1, 2, 4):
        t = tasks.make("locomotion_84", **tasks.refined("locomotion_84", f, steps=200, contact=False))
        ys.append(t.rollout(np.zeros(t.dim)).positions[-1][:, 1].mean())
    d1, d2 = abs(ys[0] - ys[1]), abs(ys[1] - ys[2])
    assert d1 < 0.01 and 0.4 * d1 < d2 < 0.6 * d1, (ys, d1, d2)


def test_batch_equals_loop_and_vmap(rng):
    t = tasks.make("locomotion_84", steps=SHORT)
    X = jnp.asarray(rng.uniform(-1, 1, (5, t.dim)), jnp.float32)
    batch = t.batch_loss(X)
    loss, grad = jax.jit(t.loss), jax.jit(jax.grad(t.loss))  # one design at a time, each compiled once
    loop = jnp.stack([loss(x) for x in X])
    vm = jax.jit(jax.vmap(t.loss))(X)
    assert_close(batch, loop)
    assert_close(vm, loop)
    vals, grads = t.batch_value_and_grad(X)
    assert_close(vals, batch)
    for i in range(len(X)):
        assert_grad_close(grads[i], grad(X[i]))


def test_float32_gradients_agree_with_float64(rng):
    t = tasks.make("locomotion_84", steps=SHORT)
    X = rng.uniform(-1, 1, (4, t.dim))
    _, g32 = t.batch_value_and_grad(jnp.asarray(X, jnp.float32))
    with jax.enable_x64(True):
        _, g64 = t.batch_value_and_grad(jnp.asarray(X, jnp.float64))
        assert g64.dtype == jnp.float64
    for a, b in zip(np.asarray(g32), np.asarray(g64)):
        assert_grad_close(a, b)


def test_same_input_same_output(rng):
    t = tasks.make("locomotion_84", steps=SHORT)
    X = jnp.asarray(rng.uniform(-1, 1, (3, t.dim)), jnp.float32)
    a = t.batch_value_and_grad(X)
    b = t.batch_value_and_grad(X)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    t2 = tasks.make("locomotion_84", steps=SHORT)
    np.testing.assert_array_equal(t2.batch_loss(X), t.batch_loss(X))


def test_compiles_once(rng):
    t = tasks.make("locomotion_84", steps=20)
    f = jax.jit(t.loss)
    for _ in range(3):
        f(jnp.asarray(rng.uniform(-1, 1, t.dim), jnp.float32)).block_until_ready()
    assert f._cache_size() == 1
    for _ in range(3):
        t.batch_value_and_grad(jnp.asarray(rng.uniform(-1, 1, (4, t.dim)), jnp.float32))
    assert t._bvg._jit._cache_size() == 1


def test_divergence_is_finite_worst_with_zero_gradient():
    # dt = 0.02 makes k dt^2 / m = 12 >> 4: the explicit integrator blows up
    t = tasks.make("locomotion_84", steps=400, dt=0.02)
    X = jnp.zeros((2, t.dim), jnp.float32).at[1].set(0.5)
    vals, grads = t.batch_value_and_grad(X)
    np.testing.assert_array_equal(vals, [t.worst_loss, t.worst_loss])
    assert t.worst_loss == 10.0
    np.testing.assert_array_equal(grads, 0.0)
    # the state froze at the first over-stretched spring, long before overflow
    params, _ = t.to_params(X)
    final = ms.simulate(t.model, t.config.physics, params, t.config.steps - 1)
    assert np.all(np.asarray(final.diverged))
    assert np.all(np.isfinite(np.asarray(final.x))) and np.abs(np.asarray(final.x)).max() < 10


def test_random_designs_rarely_diverge(rng):
    t = tasks.make("locomotion_84", steps=SHORT)
    vals = np.asarray(t.batch_loss(jnp.asarray(rng.uniform(-1, 1, (64, t.dim)), jnp.float32)))
    assert np.all(np.isfinite(vals))
    assert np.mean(vals == t.worst_loss) < 0.1


def test_bad_input():
    t = tasks.make("locomotion_84", steps=20)
    with pytest.raises(ValueError, match=r"shape \(84,\)"):
        t.loss(jnp.zeros(83))
    with pytest.raises(ValueError, match=r"\(B, 84\)"):
        t.batch_loss(jnp.zeros((2, 85)))
    # NaN: documented worst loss with zero gradient
    x = jnp.zeros(84).at[3].set(jnp.nan)
    v, g = jax.jit(jax.value_and_grad(t.loss))(x)  # compiled: the 20-step scan op by op takes 12 s
    assert float(v) == t.worst_loss and np.all(np.asarray(g) == 0)
    # out of the box: clipped
    x = jnp.full(84, 0.3).at[5].set(4.0)
    loss = jax.jit(t.loss)
    assert float(loss(x)) == float(loss(x.at[5].set(1.0)))
    with pytest.raises(ValueError, match="outside"):
        t.space.check(np.asarray(x))


def test_registry_errors():
    with pytest.raises(ValueError, match="valid tasks: .*locomotion_155.*locomotion_84"):
        tasks.make("walker")
    with pytest.raises(ValueError, match="valid keys: steps"):
        tasks.make("locomotion_84", stepz=10)
    assert {"locomotion_84", "locomotion_155"} <= set(tasks.names())
    assert tasks.make("locomotion_84", steps="30").config.steps == 30


def test_custom_task():
    space = tasks.DesignSpace(-np.ones(4), np.ones(4), [True, True, False, False])
    t = tasks.custom(lambda x: jnp.sum((x - 0.25) ** 2), space, name="quad")
    v, g = t.batch_value_and_grad(jnp.zeros((3, 4)))
    assert_close(v, [0.25, 0.25, 0.25])
    assert_close(g, -0.5 * np.ones((3, 4)))
    assert float(t.loss(jnp.full(4, 0.25))) == 0.0


def test_sharded_equals_single_device():
    code = """
import jax, jax.numpy as jnp, numpy as np
from codescape import tasks
t = tasks.make('locomotion_84', steps=60)
X = jnp.asarray(np.random.default_rng(1).uniform(-1, 1, (5, 84)), jnp.float32)
v, g = t.batch_value_and_grad(X)
print(len(jax.devices()), repr(np.asarray(v).tolist()), repr(np.asarray(g).sum(1).tolist()))
"""
    from conftest import run_python

    one = run_python(code, devices=1).split(" ", 1)
    two = run_python(code, devices=2).split(" ", 1)
    assert one[0] == "1" and two[0] == "2"
    a, b = [eval(s.split("] [")[0] + "]") for s in (one[1], two[1])]
    assert_close(a, b)


def test_copying_the_chunk_state_changes_no_number(rng, monkeypatch):
    """``scan.simulate(materialise=True)`` (the default) copies the state each
    checkpointed chunk starts from, for XLA:CPU's fusion only: the loss and its
    gradient equal those without the copy, bit for bit (chunks of 1 and 3 steps)."""
    from codescape.physics import scan

    t = tasks.make("locomotion_84", steps=40)
    X = jnp.asarray(rng.uniform(-1, 1, (2, t.dim)), jnp.float32)
    simulate = scan.simulate
    for chunk in (1, 3):
        out = []
        for materialise in (False, True):
            monkeypatch.setattr(scan, "simulate", lambda step, state, n, c=2, group=0, m=materialise, k=chunk:
                                simulate(step, state, n, k, group, m))
            out.append(jax.jit(jax.value_and_grad(lambda X: jnp.sum(t._batch_loss(X))))(X))
        (v0, g0), (v1, g1) = out
        assert np.isfinite(float(v0)) and np.abs(np.asarray(g0)).max() > 0
        np.testing.assert_array_equal(np.asarray(v1), np.asarray(v0))
        np.testing.assert_array_equal(np.asarray(g1), np.asarray(g0))
