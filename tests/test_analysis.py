"""Landscape analysis: spectra of known structure, contributions, slices, region sampling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codescape import analysis, tasks
from codescape.analysis import (contributions, effective_dimensionality, explained_variance,
                                gradient_covariance, spectrum)


def _grads(f, X):
    return np.asarray(jax.vmap(jax.grad(f))(jnp.asarray(X)))


@pytest.mark.parametrize("k", [1, 3, 7])
def test_low_rank_structure(x64, rng, k):
    n = 40
    W = rng.normal(size=(k, n))
    f = lambda x: jnp.sum(jnp.sin(jnp.asarray(W) @ x) * jnp.arange(1, k + 1))  # anisotropic g
    G = _grads(f, rng.uniform(-1, 1, (300, n)))
    lam, V = spectrum(gradient_covariance(G))
    assert np.all(np.diff(lam) <= 1e-12)  # descending
    assert np.all(lam[:k] > 1e-6 * lam[0]) and np.all(lam[k:] < 1e-10 * lam[0])
    cev = explained_variance(lam)
    assert cev[k - 1] == pytest.approx(1.0, abs=1e-10) and cev[k - 2] < 1 if k > 1 else True
    assert effective_dimensionality(lam) <= k + 1e-9
    # the eigenvectors of the non-zero eigenvalues span the row space of W
    Q, _ = np.linalg.qr(W.T)
    P = V[:, :k]
    np.testing.assert_allclose(np.linalg.norm(Q.T @ P, axis=0), 1.0, atol=1e-8)


def test_isotropic_g_gives_ed_k(x64, rng):
    n, k = 30, 4
    Q, _ = np.linalg.qr(rng.normal(size=(n, k)))
    f = lambda x: 0.5 * jnp.sum((jnp.asarray(Q.T) @ x) ** 2)  # g(z) = |z|^2 / 2: isotropic
    G = _grads(f, rng.normal(size=(20000, n)))
    lam, _ = spectrum(gradient_covariance(G))
    assert effective_dimensionality(lam) == pytest.approx(k, rel=0.01)
    assert effective_dimensionality(np.r_[np.ones(k), np.zeros(n - k)]) == pytest.approx(k, abs=1e-12)


def test_effective_dimensionality_edge_cases():
    assert effective_dimensionality(np.zeros(5)) == 0.0
    assert effective_dimensionality([2.0, 0, 0]) == pytest.approx(1.0)


def test_contributions(rng):
    space = tasks.DesignSpace(-np.ones(6), np.ones(6), [True, True, True, True, False, False])
    X = rng.uniform(-1, 1, (50, 6))
    gm = _grads(lambda x: jnp.sum(x[:4] ** 3), X)
    gc = _grads(lambda x: jnp.sum(jnp.sin(x[4:])), X)
    assert contributions(gm, space) == pytest.approx((1.0, 0.0))
    assert contributions(gc, space) == pytest.approx((0.0, 1.0))
    m, c = contributions(gm + gc, space)
    assert m + c == pytest.approx(1.0) and 0 < m < 1
    # RMS, not sums: equal per-coordinate magnitudes give (0.5, 0.5) despite 4 vs 2 coordinates
    assert contributions(np.ones((3, 6)), space) == pytest.approx((0.5, 0.5))


def test_slice_2d_equals_direct_evaluation(rng):
    task = tasks.make("locomotion_84", steps=40)
    c = rng.uniform(-0.5, 0.5, task.dim)
    u, v = np.eye(task.dim)[3], np.eye(task.dim)[80]
    a, b, vals = analysis.slice_2d(task, c, u, v, n=5, span=0.5)
    assert vals.shape == (5, 5)
    loss = jax.jit(task.loss)  # one design at a time
    for i in (0, 2, 4):
        for j in (1, 3):
            x = jnp.asarray(c + a[i] * u + b[j] * v, jnp.float32)
            assert vals[i, j] == pytest.approx(float(loss(x)), abs=1e-6)


SMALL = dict(n_regions=4, n_samples=24, population=100)


def test_region_sampling_reproducible_and_resumable(tmp_path):
    task = tasks.make("locomotion_84", steps=40)
    a = analysis.sample_regions(task, seed=3, **SMALL)
    b = analysis.sample_regions(task, seed=3, **SMALL)
    np.testing.assert_array_equal(a.eigvals, b.eigvals)
    assert a.rows == b.rows
    out = tmp_path / "an"
    with pytest.raises(KeyboardInterrupt):
        analysis.sample_regions(task, seed=3, out=out, stop_after=2, **SMALL)
    assert len(list((out / "regions").glob("r*.npz"))) == 2
    c = analysis.sample_regions(task, seed=3, out=out, **SMALL)
    np.testing.assert_allclose(c.eigvals, a.eigvals, rtol=1e-12)
    assert [r["quality"] for r in c.rows] == pytest.approx([r["quality"] for r in a.rows])
    loaded = analysis.RegionSet.load(out)
    assert len(loaded.rows) == 4
    with pytest.raises(ValueError, match="seed"):
        analysis.sample_regions(task, seed=4, out=out, **SMALL)
    for r in a.rows:
        assert r["morphology_contribution"] + r["control_contribution"] == pytest.approx(1.0)
        assert 1.0 <= r["effective_dimensionality"] <= task.dim
        assert np.isfinite(r["ftle"]) and r["ftle_max"] >= r["ftle"]


class _Growth:
    """A state that grows as exp(rate_i t) along design coordinate i (and a custom loss's
    absent trajectory): its tangents, and so its FTLE, are known exactly."""

    dim = 3

    def __init__(self, rates, steps=201, dt=0.01):
        from types import SimpleNamespace

        self.rates = jnp.asarray(rates, jnp.float32)
        self.config = SimpleNamespace(steps=steps, physics=SimpleNamespace(dt=dt))

    def state_trajectory(self, x, every):
        times = jnp.arange(0, self.config.steps, every)
        t = times[:, None] * self.config.physics.dt
        return times, jnp.exp(self.rates[None] * t) * x[None] + jnp.sin(t)  # (frames, 3)


def test_ftle_of_a_known_exponential_growth():
    key = jax.random.PRNGKey(0)
    got = analysis.ftle(_Growth([1.5, 1.5, 1.5]), np.zeros(3), key, directions=3)
    assert got["ftle"] == pytest.approx(1.5, abs=1e-4) and got["ftle_max"] == pytest.approx(1.5, abs=1e-4)
    # along one growing axis of three the mean over directions lies below the largest; a contracting
    # system has a negative exponent
    mixed = analysis.ftle(_Growth([3.0, 0.0, 0.0]), np.zeros(3), key, directions=8)
    assert 0 < mixed["ftle"] < mixed["ftle_max"] < 3.0 + 1e-4
    assert analysis.ftle(_Growth([-2.0, -2.0, -2.0]), np.zeros(3), key)["ftle"] == pytest.approx(-2.0, abs=1e-4)
    with pytest.raises(ValueError, match="directions must be >= 1"):
        analysis.ftle(_Growth([1.0] * 3), np.zeros(3), key, directions=0)


def test_small_analysis_end_to_end_writes_every_figure(tmp_path):
    from codescape.cli import main

    out = tmp_path / "an"
    assert main(["analyze", "--task", "locomotion_84", "--regions", "3", "--samples", "20", "--population", "100",
                 "--set", "steps=40", "--out", str(out), "--quiet"]) == 0
    assert main(["plot", str(out), "--grid", "4", "--out", str(tmp_path / "fig")]) == 0
    for stem in ("eigenspectrum", "dimensionality", "coupling", "slices_mc_locomotion_84", "slices_eig_locomotion_84"):
        for ext in ("png", "pdf"):
            f = tmp_path / "fig" / f"{stem}.{ext}"
            assert f.exists() and f.stat().st_size > 1000, f
    rows = __import__("codescape").io.read_table(out / "regions.csv")
    assert len(rows) == 3 and set(rows[0]) >= {"quality", "effective_dimensionality", "morphology_contribution"}
