"""Tests driven by the registries: every task and every algorithm, with no per-entry code.

A new task or algorithm registered in ``codescape`` is tested here for free.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks

from conftest import assert_close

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


@pytest.mark.parametrize("name", tasks.names())
def test_finite_losses_and_gradients_and_batch_equals_loop(name, rng):
    t = small(name)
    X = jnp.asarray(rng.uniform(-1, 1, (16, t.dim)), jnp.float32)  # the smoke study's batch: one compilation
    L, G = t.batch_value_and_grad(X)
    assert np.all(np.isfinite(np.asarray(L))) and np.all(np.isfinite(np.asarray(G)))
    assert np.any(np.asarray(G) != 0)
    assert_close(t.batch_loss(X), L)
    loop = np.array([float(jax.jit(t.loss)(x)) for x in X])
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
