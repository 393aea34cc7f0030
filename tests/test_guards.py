"""GC-PFO's numerical guards, each on a constructed input that triggers it: gradients
too large for their norm or their covariance, gradients with some non-finite entries,
moves that are not finite, the spring length at zero, frozen regions made visible, and
an algorithm instance's population and iterations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks
from codescape.optim.base import sanitize

N, P, R = 8, 10, 2


def _inputs(seed=0):
    rng = np.random.default_rng(seed)
    X = jnp.asarray(rng.uniform(-0.5, 0.5, (R * P, N)), jnp.float32)
    L = jnp.asarray(rng.normal(size=R * P), jnp.float32)
    G = jnp.asarray(rng.normal(size=(R * P, N)) * rng.uniform(0.5, 2.0, (R * P, 1)), jnp.float32)
    return X, L, G


@pytest.mark.parametrize("grad_norm", ["raw", "unit"])
def test_huge_gradients_neither_overflow_the_norm_nor_the_covariance(grad_norm):
    """Gradients of 1e25 (their squares overflow float32) give the same moves as the same
    gradients scaled down by a power of two; before the guard, the unit reading zeroed them
    (norm inf) and the raw reading made the region NaN (inf / inf)."""
    a = optim.make("gc-pfo", population=R * P, particles=P, iterations=5, grad_norm=grad_norm,
                   bounds="evaluate-clipped")
    X, L, G = _inputs()
    big = G * 2.0**83  # about 1e25
    assert not np.isfinite(float(jnp.sum(big[0] ** 2)))  # the unscaled norm would overflow
    state = a.init(jax.random.PRNGKey(0), N)
    got, want = optim.jitted(a, "tell")(state, X, L, big), optim.jitted(a, "tell")(state, X, L, G)
    assert np.all(np.isfinite(np.asarray(got.x)))
    assert np.all(np.asarray(got.diag["frozen"]) == 0) and np.all(np.isfinite(np.asarray(got.diag["lam_max"])))
    # unit: scale-free, bit for bit; raw: eps of Eq. (5) is negligible against eigenvalues of 1e50
    tol = 0.0 if grad_norm == "unit" else 1e-6
    np.testing.assert_allclose(np.asarray(got.x), np.asarray(want.x), rtol=tol, atol=tol)


def test_a_gradient_with_some_non_finite_entries_counts_as_missing():
    X, L, G = _inputs()
    G = G.at[P:].set(0.0)  # region 1: no gradient but particle P's
    bad = G.at[P].set(G[P].at[0].set(jnp.nan))  # ... whose first entry is NaN
    _, San = sanitize(L, bad)
    assert np.all(np.asarray(San[P]) == 0) and np.array_equal(np.asarray(San[:P]), np.asarray(G[:P]))
    a = optim.make("gc-pfo", population=R * P, particles=P, iterations=5)
    state = a.init(jax.random.PRNGKey(0), N)
    for grads in (bad, San):  # told raw or sanitised, the region sees no gradient at all: frozen
        new = optim.jitted(a, "tell")(state, X, L, grads)
        assert np.asarray(new.diag["frozen"]).tolist() == [0.0, 1.0]
        assert np.all(np.isfinite(np.asarray(new.x)))


@pytest.mark.parametrize("algo", ["gc-pfo", "pfo"])
def test_a_move_that_is_not_finite_is_refused_and_counted(algo):
    """sigma = 3e38 makes the moves overflow: no particle takes them, each stays where it
    was resampled, and the diagnostics count them."""
    a = optim.make(algo, population=R * P, particles=P, iterations=5, sigma=3e38, bounds="evaluate-clipped")
    X, L, G = _inputs()
    state = a.init(jax.random.PRNGKey(0), N)
    new = optim.jitted(a, "tell")(state, X, L, G)
    x = np.asarray(new.x).reshape(R, P, N)
    assert np.all(np.isfinite(x))
    refused = np.asarray(new.diag["nonfinite"])
    assert refused.sum() > 0 and np.all(refused <= P)
    Xr = np.asarray(X).reshape(R, P, N)
    for r in range(R):  # every particle is one of its region's evaluated particles, or moved finitely
        stayed = (np.abs(x[r][:, None] - Xr[r][None]).max(axis=2) == 0).any(axis=1)
        assert stayed.sum() >= refused[r]


def test_the_finger_spring_has_a_finite_gradient_at_zero_length(x64):
    from codescape.physics import ladder, pbd

    lad, n = ladder.Ladder(nb=1), 1
    x = jnp.asarray(np.random.default_rng(0).normal(size=(lad.n_particles, 2, n)))
    x = x.at[2].set(x[0])  # rung 1's first particle on rung 0's: the side spring between them has length 0
    k = jnp.ones((lad.n_springs, n))
    target = jnp.full((lad.n_springs, n), 0.5)
    g = jax.grad(lambda x: jnp.sum(pbd.spring_forces(lad, k, target, x) ** 2))(x)
    assert np.all(np.isfinite(np.asarray(g)))


def _dead_region_task():
    """A loss whose gradient is zero wherever x[0] > 0 (a plateau): regions there freeze."""
    space = tasks.DesignSpace(-np.ones(4), np.ones(4), np.array([True, True, False, False]))
    return tasks.custom(lambda x: jnp.where(x[0] > 0, 1.0, jnp.sum(x**2)), space, name="plateau",
                        info=tasks.TaskInfo(population=40))


def test_frozen_region_iterations_are_counted_in_the_result():
    res = cs.optimize(_dead_region_task(), "gc-pfo", budget=400, seed=0, particles=10, sigma=0.05)
    frozen, total = res.frozen_region_iterations
    assert total == 4 * 10 and 0 < frozen < total
    assert frozen == sum(r["frozen"] for r in res.regions)


def test_an_instance_keeps_its_population_and_its_iterations_must_agree():
    task = _dead_region_task()  # population 40
    res = cs.optimize(task, optim.GCPFO(population=500, particles=10), budget=1000, seed=0)  # the old class default
    assert res.algorithm.population == 500 and len(res.history) == 2
    assert cs.optimize(task, optim.GCPFO(particles=10), budget=400, seed=0).algorithm.population == 40
    with pytest.raises(ValueError, match=r"iterations=7 .* plans 10"):
        cs.optimize(task, optim.GCPFO(particles=10, iterations=7), budget=400, seed=0)
    with pytest.raises(ValueError, match=r"iterations=7 .* plans 10"):
        cs.optimize(task, "gc-pfo", budget=400, seed=0, particles=10, iterations=7)
    assert cs.optimize(task, optim.GCPFO(particles=10, iterations=10), budget=400, seed=0).algorithm.iterations == 10
    with pytest.raises(ValueError, match="population=100 and the algorithm's population=500"):
        cs.optimize(task, optim.GCPFO(population=500), budget=1000, seed=0, population=100)
    with pytest.raises(ValueError, match="population is not set"):
        optim.GCPFO().init(jax.random.PRNGKey(0), 4)
