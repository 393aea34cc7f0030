"""GC-PFO's options beyond the paper (``optim/pfo.py``), each on a constructed input
whose answer is known: the step geometry, the clipped covariance, shrinkage towards
the isotropic step, the gradient drift, the trust radius and the reseeding of dead
regions; and that every default leaves the literal algorithm's program as it was."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks
from codescape.optim.covariance import bias, clip_factor, gradient_eigenpairs

N, P, R, SIGMA = 16, 400, 2, 0.01


def _tell(G, L=None, X=None, **kw):
    """One ``tell`` on R regions of P particles, every particle of a region at the same point
    (so the resampled point is known whatever is drawn); returns the moves and the state."""
    a = optim.make("gc-pfo", population=R * P, particles=P, iterations=5, sigma=SIGMA, **kw)
    X = jnp.zeros((R * P, N)) if X is None else X
    L = jnp.zeros(R * P) if L is None else L
    state = a.init(jax.random.PRNGKey(0), N)
    new = optim.jitted(a, "tell")(state, X, L, G if a.uses_grad else None)
    return np.asarray(new.x).reshape(R, P, N) - np.asarray(X).reshape(R, P, N), new


def _rank_one(rng, direction=0):
    """Every gradient along one axis, with heavy-tailed lengths: C has rank one."""
    G = np.zeros((R * P, N), np.float32)
    G[:, direction] = rng.lognormal(0.0, 1.0, R * P) * rng.choice([-1, 1], R * P)
    return jnp.asarray(G)


def test_every_default_is_the_literal_program():
    literal = optim.make("gc-pfo", iterations=3)
    spelled = optim.make("gc-pfo", iterations=3, step="literal", grad_norm="raw", shrinkage=0.0, grad_step=0.0, trust=None,
                         dead="keep")
    assert spelled.static() == literal.static()
    assert set(spelled.hp()) == set(literal.hp())  # no new leaves in the state: older checkpoints still load
    assert "reseeded" not in literal.diagnostic_names
    # an option's value is read from the state: one program for every value, another only when it is on
    assert optim.make("gc-pfo", shrinkage=0.3).static() == optim.make("gc-pfo", shrinkage=0.9).static()
    assert optim.make("gc-pfo", shrinkage=0.3).static() != literal.static()


def test_sqrt_step_covariance_is_c_over_its_mean_eigenvalue(rng):
    n, k = 12, 5
    G = jnp.asarray(rng.normal(size=(k, n)) * rng.lognormal(0, 2, (k, 1)), jnp.float32)
    lam, V = gradient_eigenpairs(G)
    C = np.asarray(G.T @ G, np.float64)
    B = np.asarray(bias(lam, V, n, 0.0, sqrt=True), np.float64)
    np.testing.assert_allclose(B @ B.T, C / (np.trace(C) / n), rtol=1e-4, atol=1e-5 * np.abs(C).max() / np.trace(C) * n)
    lit = np.asarray(bias(lam, V, n, 0.0), np.float64)
    np.testing.assert_allclose(lit @ lit.T, (B @ B.T) @ (B @ B.T), rtol=1e-3, atol=1e-4)


def test_step_lengths_of_each_geometry_on_a_rank_one_covariance(rng):
    """C of rank one: Lambda~ = n, so the paper's step is sigma n long along the axis, the
    sqrt step sigma sqrt(n), PFO's isotropic step sigma sqrt(n) in every direction; a share a
    of the isotropic step gives sigma^2 ((1 - a) n^2 + a n) in mean square."""
    G = _rank_one(rng)

    def rms(**kw):
        d, new = _tell(G, **kw)
        per_region = np.sqrt(np.mean(np.sum(d**2, axis=2), axis=1))
        np.testing.assert_allclose(np.asarray(new.diag["step_rms"]), per_region, rtol=1e-5)
        return np.sqrt(np.mean(np.sum(d**2, axis=2))) / SIGMA, d

    lit, d = rms()
    assert lit == pytest.approx(N, rel=0.1) and np.abs(d[..., 1:]).max() < 1e-6  # along the gradients only
    sq, d = rms(step="sqrt")
    assert sq == pytest.approx(np.sqrt(N), rel=0.1) and np.abs(d[..., 1:]).max() < 1e-6
    iso, d = rms(shrinkage=1.0)
    assert iso == pytest.approx(np.sqrt(N), rel=0.1)
    np.testing.assert_allclose(np.std(d[..., 1:]) / SIGMA, 1.0, rtol=0.05)  # every direction alike
    half, _ = rms(shrinkage=0.5)
    assert half == pytest.approx(np.sqrt(0.5 * N**2 + 0.5 * N), rel=0.1)


def test_clip_caps_each_norm_at_the_median_of_the_region():
    norm = jnp.asarray([[1.0, 2.0, 3.0, 1e12, 0.0]]).reshape(1, 5, 1)  # median of the non-zero: 2.5
    f = np.asarray(clip_factor(norm)).ravel()
    np.testing.assert_allclose(f * np.asarray(norm).ravel(), [1.0, 2.0, 2.5, 2.5, 0.0], rtol=1e-6)
    assert f[-1] == 1.0  # a missing gradient stays missing
    assert np.all(np.asarray(clip_factor(jnp.zeros((2, 3, 1)))) == 1.0)  # a region with none


def test_clip_keeps_one_huge_gradient_from_setting_the_covariance(rng):
    """One gradient 1e6 times the others along e0, the rest along e1: raw, C is e0 alone (the
    moves lie along e0); clipped at the median, e1 carries almost all of the weight (C from
    the evaluated particles, so that every region holds the huge one)."""
    G = np.zeros((R * P, N), np.float32)
    G[:, 1] = rng.normal(size=R * P)
    G[::P, :] = 0.0
    G[::P, 0] = 1e6
    for reading, axis in (("raw", 0), ("clip", 1)):
        d, _ = _tell(jnp.asarray(G), grad_norm=reading, cov_from="evaluated")
        share = np.sum(d[..., axis] ** 2) / np.sum(d**2)
        assert share > 0.95, (reading, share)


def test_the_gradient_step_moves_against_the_agreeing_gradients(rng):
    """Same key, so the same resampling and noise: the drift is the difference of the moves,
    -grad_step x agreement x sigma sqrt(n) x the unit gradient; agreement 1 when every gradient
    points the same way, the length of the mean unit gradient otherwise."""
    g = 0.5
    G = jnp.tile(jnp.asarray(rng.normal(size=N), jnp.float32), (R * P, 1)) * jnp.asarray(
        rng.uniform(0.1, 10, (R * P, 1)), jnp.float32)
    base, _ = _tell(G, step="sqrt")
    moved, _ = _tell(G, step="sqrt", grad_step=g)
    unit = np.asarray(G[0]) / np.linalg.norm(np.asarray(G[0]))
    np.testing.assert_allclose(moved - base, -g * SIGMA * np.sqrt(N) * np.broadcast_to(unit, base.shape), atol=1e-6)
    # gradients pointing anywhere: the drift shrinks with their agreement
    G = jnp.asarray(rng.normal(size=(R * P, N)), jnp.float32)
    base, _ = _tell(G, step="sqrt")
    moved, _ = _tell(G, step="sqrt", grad_step=g)
    U = np.asarray(G).reshape(R, P, N)
    U = U / np.linalg.norm(U, axis=2, keepdims=True)
    agreement = np.linalg.norm(U.mean(axis=1), axis=1)
    assert np.all(agreement < 0.2)
    lengths = np.linalg.norm(moved - base, axis=2)
    np.testing.assert_allclose(lengths, np.broadcast_to((g * agreement * SIGMA * np.sqrt(N))[:, None], lengths.shape),
                               rtol=1e-3)


def test_trust_bounds_every_move(rng):
    G = _rank_one(rng)
    free, _ = _tell(G)
    bounded, _ = _tell(G, trust=0.05)
    size_free, size = np.linalg.norm(free, axis=2), np.linalg.norm(bounded, axis=2)
    assert size_free.max() > 0.05 and size.max() <= 0.05 * (1 + 1e-5)
    short = size_free <= 0.05  # moves shorter than the radius are untouched, longer ones keep their direction
    np.testing.assert_allclose(bounded[short], free[short], atol=1e-7)
    long = ~short
    np.testing.assert_allclose(bounded[long] / size[long][:, None], free[long] / size_free[long][:, None], atol=1e-5)


@pytest.mark.parametrize("algo", ["gc-pfo", "pfo"])
def test_a_dead_region_is_reseeded_from_the_best_particles(rng, algo):
    """Region 0 has no finite loss (and so no gradient); region 1's particles sit at +0.5
    with finite losses: reseeded, region 0 continues from them with isotropic steps; kept
    (the paper), it stays where it was."""
    X = np.zeros((R * P, N), np.float32)
    X[P:] = 0.5
    L = np.full(R * P, np.inf, np.float32)
    L[P:] = rng.normal(size=P)
    G = np.zeros((R * P, N), np.float32)
    G[P:] = rng.normal(size=(P, N))
    kw = dict(L=jnp.asarray(L), X=jnp.asarray(X))
    a = optim.make(algo, population=R * P, particles=P, iterations=5, sigma=SIGMA, dead="reseed")
    assert "reseeded" in a.diagnostic_names
    new = optim.jitted(a, "tell")(a.init(jax.random.PRNGKey(0), N), jnp.asarray(X), jnp.asarray(L), jnp.asarray(G) if a.uses_grad else None)
    x = np.asarray(new.x).reshape(R, P, N)
    assert np.asarray(new.diag["reseeded"]).tolist() == [1.0, 0.0]
    np.testing.assert_allclose(x[0].mean(), 0.5, atol=3 * SIGMA / np.sqrt(P * N))
    np.testing.assert_allclose(np.std(x[0] - 0.5), SIGMA, rtol=0.05)
    if algo == "gc-pfo":
        kept, _ = _tell(jnp.asarray(G), **kw)
        assert np.all(kept[0] == 0)  # the literal reading: frozen where it was


def test_options_on_a_task_run_resume_and_stay_finite(tmp_path):
    task = tasks.make("locomotion_84", steps=60)
    opts = dict(step="sqrt", grad_norm="clip", shrinkage=0.5, grad_step=0.3, trust=0.5, dead="reseed",
                loss_scaling="standardize")
    kw = dict(budget=900, seed=5, population=100, checkpoint_every=2, **opts)  # one chunk length: one program
    full = cs.optimize(task, "gc-pfo", **kw)
    assert np.isfinite(full.best_loss) and np.all(np.isfinite(np.asarray(full.state.x)))
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, "gc-pfo", out=out, stop_after=5, **kw)
    resumed = cs.optimize(task, "gc-pfo", out=out, resume=True, **kw)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    np.testing.assert_array_equal(resumed.best_x, full.best_x)


@pytest.mark.parametrize("kw, words", [
    (dict(step="half"), "step must be one of ('literal', 'sqrt')"),
    (dict(dead="revive"), "dead must be one of ('keep', 'reseed')"),
    (dict(grad_norm="median"), "grad_norm must be one of ('raw', 'unit', 'clip')"),
    (dict(shrinkage=1.5), "shrinkage must lie in [0, 1]"),
    (dict(grad_step=-1.0), "grad_step must be >= 0"),
    (dict(trust=0.0), "trust must be > 0"),
])
def test_bad_options_name_the_valid_choices(kw, words):
    with pytest.raises(ValueError) as e:
        optim.make("gc-pfo", **kw)
    assert words in str(e.value)
    with pytest.raises(ValueError, match="pfo uses no gradients: grad_step must be 0"):
        optim.make("pfo", grad_step=0.5)


def test_the_preset_is_gc_pfo_with_other_defaults_and_its_ablation_follows_them():
    from codescape.study import plan as pl

    plus, literal = optim.make("gc-pfo+"), optim.make("gc-pfo")
    assert isinstance(plus, optim.GCPFO) and "gc-pfo+" in optim.names()
    opts = pl.variant_options("gc-pfo+")
    assert opts and all(getattr(plus, k) != getattr(literal, k) for k in opts)
    spelled = optim.make("gc-pfo", **opts)  # the preset is those options and nothing else
    assert all(getattr(spelled, f.name) == getattr(plus, f.name) for f in dataclasses.fields(plus))
    assert opts == {"loss_scaling": "standardize", "shrinkage": 1.0, "grad_step": 3.0, "dead": "reseed"}  # frozen
    rows = pl.variant_ablation("gc-pfo+")
    assert rows[0] == ("variant", "gc-pfo+", {}) and ("w/o P3", "gc-pfo-no-p3", opts) in rows
    assert any(a == "gc-pfo-no-p2" for _, a, _ in rows) == (opts.get("shrinkage") != 1.0)  # no P2 without C
    assert rows[-1][1:] == ("pfo", {k: v for k, v in opts.items() if k == "loss_scaling"})


def test_round_twos_preset_is_gc_pfo_plus_with_the_guidance_options():
    plus, pp = optim.make("gc-pfo+"), optim.make("gc-pfo++")
    assert isinstance(pp, optim.GCPFOPlus) and optim.names().index("gc-pfo++") == optim.names().index("gc-pfo+") + 1
    differ = {f.name: getattr(pp, f.name) for f in dataclasses.fields(pp) if getattr(pp, f.name) != getattr(plus, f.name)}
    assert differ == {"selection_cov": 0.2, "chaos_trust": 1.0, "momentum": 0.02}  # frozen from its tuning sweep's "all"
    spelled = optim.make("gc-pfo", loss_scaling="standardize", shrinkage=1.0, grad_step=3.0, dead="reseed", **differ)
    assert all(getattr(spelled, f.name) == getattr(pp, f.name) for f in dataclasses.fields(pp))


def test_no_p2_from_p_cuts_from_the_first_iteration():
    n, p = 10, 4
    lam = jnp.arange(n, 0, -1, dtype=jnp.float32)
    V = jnp.eye(n)

    def kept(k_from, i):
        a = optim.make("gc-pfo-no-p2", population=2 * p, particles=p, iterations=5, k_from=k_from)
        state = a.init(jax.random.PRNGKey(0), n)
        B = np.asarray(a.directions(lam, V, i, state, 1e-8))
        return int(np.sum(np.linalg.norm(B, axis=0) > 1e-6))

    assert kept("n", 0) == n and kept("particles", 0) == p  # from n cuts nothing while k >= P
    assert kept("n", 4) == kept("particles", 4) == 1
    with pytest.raises(ValueError, match=r"k_from must be one of \('n', 'particles'\)"):
        optim.make("gc-pfo-no-p2", k_from="rank")
