"""GC-PFO's options of ``optim/guidance.py``: gradient trust that follows the
chaos, a covariance learned from selection, momentum per particle; each on a constructed input
whose answer is known, and every default leaving the literal program as it was."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks
from codescape.optim import guidance


def test_every_round_two_default_is_the_literal_program():
    literal = optim.make("gc-pfo", iterations=3, population=100)
    spelled = optim.make("gc-pfo", iterations=3, population=100, chaos_trust=0.0, selection_cov=0.0, momentum=0.0)
    assert spelled.static() == literal.static() and set(spelled.hp()) == set(literal.hp())
    state = literal.init(jax.random.PRNGKey(0), 4)
    assert state.extra == {} and "trust" not in literal.diagnostic_names  # no new leaves: old checkpoints load
    on = optim.make("gc-pfo", population=100, iterations=3, chaos_trust=1.0, selection_cov=0.2, momentum=0.01)
    assert on.static() == optim.make("gc-pfo", population=100, iterations=3, chaos_trust=2.0, selection_cov=0.5,
                                     momentum=0.1).static()  # values in the state: one program
    s = on.init(jax.random.PRNGKey(0), 4)
    assert set(s.extra) == {"cov", "m", "v", "count"} and s.extra["cov"].shape == (2, 4)


def test_trust_is_one_where_gradients_agree_and_falls_with_disagreement_and_tails(rng):
    hp = {"chaos_trust": jnp.asarray(1.0)}
    same = jnp.ones((1, 64, 8))
    np.testing.assert_allclose(guidance.trust_weight(same, hp), [1.0], rtol=1e-6)
    anywhere = jnp.asarray(rng.normal(size=(1, 400, 8)))
    w = float(guidance.trust_weight(anywhere, hp)[0])
    assert w < 0.15  # agreement about 1 / sqrt(P) = 0.05, and a tail of a few
    tailed = same.at[0, 0].multiply(100.0)  # one gradient 100 times the others': the tail
    assert float(guidance.trust_weight(tailed, hp)[0]) == pytest.approx(1 / 100, rel=1e-3)
    assert float(guidance.trust_weight(jnp.zeros((1, 4, 8)), hp)[0]) == 0.0  # no gradient: no trust


def test_the_learned_covariance_grows_along_what_selection_keeps():
    X = jnp.zeros((1, 6, 3)).at[0, :, 0].set(jnp.linspace(-1, 1, 6))  # evaluated along axis 0 only
    D = guidance.selection_covariance(jnp.ones((1, 3)), X, X, sigma=0.5, rate=1.0)
    assert float(D[0, 0]) == pytest.approx(3.0) and float(D[0, 1]) == 0.0  # all of it along axis 0, mean 1
    half = guidance.selection_covariance(jnp.ones((1, 3)), X, X, sigma=0.5, rate=0.5)
    assert float(jnp.mean(half)) == pytest.approx(1.0) and float(half[0, 0]) > float(half[0, 1]) > 0


def test_momentum_is_carried_through_the_resampling_and_moves_as_adam():
    m = jnp.zeros((1, 3, 2)).at[0, 2].set(jnp.asarray([0.5, -0.5]))
    v = jnp.zeros((1, 3, 2)).at[0, 2].set(0.1)
    count = jnp.asarray([[0, 0, 5]])
    idx = jnp.asarray([[2, 2, 0]])  # two survivors of particle 2, one of particle 0
    g = jnp.ones((1, 3, 2))
    m2, v2, c2, move = guidance.adam_moments(m, v, count, g, idx)
    np.testing.assert_allclose(m2[0, 0], 0.9 * np.array([0.5, -0.5]) + 0.1)  # particle 2's moments, updated
    assert c2.tolist() == [[6, 6, 1]]
    np.testing.assert_allclose(move[0, 2], 1.0, rtol=1e-3)  # particle 0's first step of Adam: 1 per coordinate


def test_round_two_on_a_task_runs_resumes_and_stays_finite(tmp_path):
    task = tasks.make("locomotion_84", steps=60)
    opts = dict(chaos_trust=1.0, selection_cov=0.2, momentum=0.02, shrinkage=0.5, grad_step=0.3,
                loss_scaling="standardize", dead="reseed")
    kw = dict(budget=900, seed=5, population=100, checkpoint_every=2, **opts)
    full = cs.optimize(task, "gc-pfo", **kw)
    assert np.isfinite(full.best_loss) and np.all(np.isfinite(np.asarray(full.state.x)))
    assert 0 < full.history[-1]["trust"] <= 1
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, "gc-pfo", out=out, stop_after=5, **kw)
    resumed = cs.optimize(task, "gc-pfo", out=out, resume=True, **kw)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    pfo = cs.optimize(task, "pfo", budget=300, population=100, selection_cov=0.3)  # PFO learns its covariance too
    assert np.isfinite(pfo.best_loss)
    with pytest.raises(ValueError, match="pfo uses no gradients: chaos_trust and momentum must be 0"):
        optim.make("pfo", momentum=0.1)
    with pytest.raises(ValueError, match="selection_cov in \\[0, 1\\]"):
        optim.make("gc-pfo", selection_cov=2.0)
