"""The peers the paper did not run: Guided ES fed the gradient at its mean, Sep-CMA-ES
and ASEBO, with the grids the study tunes them over."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim
from codescape.optim.base import evaluation
from codescape.study import scale


@pytest.fixture
def bowl():
    space = cs.tasks.DesignSpace(-jnp.ones(6), jnp.ones(6), jnp.arange(6) < 3, [f"p{i}" for i in range(6)])
    return cs.tasks.custom(lambda x: jnp.sum((x - 0.3) ** 2 * jnp.arange(1, 7)), space, name="bowl")


def test_guided_es_takes_one_gradient_per_iteration_at_its_mean_into_its_subspace(bowl):
    a = optim.make("guided-es", population=5, iterations=10, learning_rate=0.5, sigma=0.3, subspace=2)
    state = a.init(jax.random.PRNGKey(0), bowl.dim)
    X, state = a.ask(jax.random.PRNGKey(1), state)
    assert X.shape == (5, 6) and np.allclose(X[0], state.es.mean)  # the mean first, then 2 antithetic pairs
    assert np.allclose(X[1:3] - X[0], -(X[3:5] - X[0]), atol=1e-6)
    L, G = evaluation(bowl, a)(X)
    np.testing.assert_allclose(G[0], jax.grad(bowl.loss)(X[0]), rtol=1e-5)
    assert not np.any(G[1:])  # the samples take no gradient
    np.testing.assert_allclose(L, jax.vmap(bowl.loss)(X), rtol=1e-6)
    state = a.tell(state, X, L, G)
    np.testing.assert_allclose(state.es.grad, G[0])  # it enters the subspace at the next ask
    _, state = a.ask(jax.random.PRNGKey(2), state)
    np.testing.assert_allclose(state.es.grad_subspace[:, -1], G[0])
    res = cs.optimize(bowl, "guided-es", budget=5 * 60, population=5, seed=0, learning_rate=0.5, sigma=0.3)
    assert res.evaluations == 300 and res.best_loss < 0.5 * res.history[0]["iter_best_loss"]  # it descends


@pytest.mark.parametrize("name", ["sep-cma-es", "asebo", "guided-es"])
def test_each_peer_lowers_the_loss_in_a_sweep(bowl, name):
    pop = 9 if name == "guided-es" else 8
    kw = {} if name == "sep-cma-es" else {"learning_rate": 0.3}
    runs = cs.optimize_many(bowl, name, seeds=[0], hparams={"sigma": [0.2, 0.4]}, budget=pop * 40, population=pop, **kw)
    assert all(r.best_loss < 0.5 * r.history[0]["iter_best_loss"] for r in runs), [r.best_loss for r in runs]


def test_the_peers_declare_grids_the_size_of_cma_es():
    sc = scale("paper")
    g = optim.resolve("guided-es").study_grid(sc, "locomotion_84")
    assert len(g) == 8 and {p for _, p in g} == {51}  # 50 antithetic samples and the mean
    assert sorted({hp["learning_rate"] for hp, _ in g}) == pytest.approx([1e-3, 1e-2, 0.1, 1.0])  # evosax's 1e-3 and up
    assert sorted({hp["sigma"] for hp, _ in g}) == [0.1, 0.4]
    assert optim.resolve("guided-es").tuned == "learning_rate"
    assert {p for _, p in optim.resolve("asebo").study_grid(sc, "locomotion_155")} == {50}
    assert optim.resolve("sep-cma-es").study_grid(sc, "locomotion_155") == optim.resolve("cma-es").study_grid(
        sc, "locomotion_155")
    assert len(optim.resolve("guided-es").study_grid(scale("smoke"), "locomotion_84")) == 4  # 2 rates x 2 sigmas
    with pytest.raises(ValueError, match="population must be at least 3"):
        optim.make("guided-es", population=2)
