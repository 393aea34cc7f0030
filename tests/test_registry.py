"""Tests driven by the registries: every task and every algorithm, with no per-entry code.

A new task or algorithm registered in ``codescape`` is tested here for free.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks

from conftest import assert_close, grouped

#: the paper's Table I: (morphology, control) per task
PAPER_DIMS = {"locomotion_84": (72, 12), "locomotion_155": (122, 33), "manipulation_216": (200, 16),
              "manipulation_320": (300, 20)}


def small(name):
    t = tasks.make(name)
    return tasks.make(name, **t.info.small)


def test_every_registered_task_is_in_the_paper_table():
    assert sorted(PAPER_DIMS) == tasks.names()


@pytest.mark.parametrize("name", tasks.names())
def test_dims_groups_and_metadata(name):
    t = tasks.make(name)
    m, c = PAPER_DIMS[name]
    assert (t.space.n_morphology, t.space.n_control, t.dim) == (m, c, m + c)
    assert len(t.space.names) == t.dim and len(set(t.space.names)) == t.dim
    assert t.region_samples > t.dim  # more samples than dimensions (paper)
    assert t.info.population in (250, 500)
    with pytest.raises(AttributeError, match="immutable"):
        t.vg_sub_batch = 3


@pytest.mark.parametrize("name", [grouped(n) for n in tasks.names()])
def test_finite_losses_and_gradients_and_batch_equals_loop(name, rng):
    t = small(name)
    X = jnp.asarray(rng.uniform(-1, 1, (16, t.dim)), jnp.float32)  # the smoke study's batch: one compilation
    L, G = t.batch_value_and_grad(X)
    assert np.all(np.isfinite(np.asarray(L))) and np.all(np.isfinite(np.asarray(G)))
    assert np.any(np.asarray(G) != 0)
    assert_close(t.batch_loss(X), L)
    loss = jax.jit(t.loss)  # one design at a time, compiled once
    loop = np.array([float(loss(x)) for x in X])
    np.testing.assert_allclose(loop, np.asarray(L), rtol=1e-4, atol=1e-5)


def _quadratic_task():
    n = 6
    space = tasks.DesignSpace(-np.ones(n), np.ones(n), np.arange(n) < 3)
    target = jnp.linspace(-0.5, 0.5, n)
    return tasks.custom(lambda x: jnp.sum((x - target) ** 2), space, name="quadratic",
                        info=tasks.TaskInfo(population=100))


@pytest.mark.parametrize("algo", optim.names())
def test_every_algorithm_runs_and_a_numeric_sweep_compiles_once(algo):
    task = _quadratic_task()
    cls = type(optim.make(algo))
    hp = cls.numeric[0]
    base = getattr(optim.make(algo), hp)
    first = cs.optimize(task, algo, budget=300, seed=0, **{hp: base})
    assert len(first.history) == 3 and first.evaluations == 300
    assert np.isfinite(first.best_loss) and np.all(np.abs(first.best_x) <= 1)
    assert first.best_loss <= first.history[0]["iter_best_loss"]
    tell = optim.jitted(first.algorithm, "tell")
    n_compiled = tell._cache_size()
    second = cs.optimize(task, algo, budget=300, seed=0, **{hp: base * 0.5})
    assert optim.jitted(second.algorithm, "tell") is tell
    assert tell._cache_size() == n_compiled  # another value of a numeric hyperparameter: no recompilation
    assert getattr(second.algorithm, hp) == base * 0.5


@pytest.mark.parametrize("algo", optim.names())
def test_every_budget_shares_one_program(algo):
    short, long = optim.make(algo, iterations=3), optim.make(algo, iterations=40)
    for method in ("ask", "tell"):
        assert optim.jitted(short, method) is optim.jitted(long, method)


def test_gc_pfo_readings_share_one_program_and_each_acts():
    """The readings are bools in the state: one compiled ``tell`` serves them all, and each
    moves the particles elsewhere than the literal reading does."""
    from codescape.optim import pfo

    n, P, R = 6, 8, 2
    rng = np.random.default_rng(0)
    X = jnp.asarray(rng.uniform(-0.5, 0.5, (R * P, n)), jnp.float32)
    L = jnp.asarray(rng.normal(size=R * P), jnp.float32)
    G = jnp.asarray(rng.normal(size=(R * P, n)) * rng.uniform(0.1, 10, (R * P, 1)), jnp.float32).at[:P].set(0.0)
    literal = optim.make("gc-pfo", population=R * P, particles=P, iterations=5)
    tell = optim.jitted(literal, "tell")
    start = literal.init(jax.random.PRNGKey(0), n)
    ref = tell(start, X, L, G)
    other = {"cov_from": "evaluated", "loss_scaling": "standardize", "grad_norm": "unit", "zero_grad": "isotropic"}
    assert set(other) == {k for k, _, _ in pfo.SWITCHES}
    for k, v in other.items():
        a = optim.make("gc-pfo", population=R * P, particles=P, iterations=5, **{k: v})
        assert optim.jitted(a, "tell") is tell
        state = a.init(jax.random.PRNGKey(0), n)
        flipped = [name for _, _, name in pfo.SWITCHES if bool(state.hp[name]) != bool(start.hp[name])]
        assert flipped == [name for f, _, name in pfo.SWITCHES if f == k]
        new = tell(state, X, L, G)
        moved = np.abs(np.asarray(new.x) - np.asarray(ref.x)).max(axis=(1, 2)) > 1e-6  # per region
        # region 0 has no gradient: the isotropic fallback moves it (and only it); another reading
        # of the gradients does not, another resampling may
        if k == "zero_grad":
            assert moved.tolist() == [True, False]
        else:
            assert moved[1] and (k == "loss_scaling" or not moved[0]), k
