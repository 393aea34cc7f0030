"""Every formula a reported number or a landscape reading rests on, on a small case worked by hand:
the expected number is written here, so that another constant, exponent, sign or kind
of average turns the test red. The study's own definitions (margin, improvement, efficiency, ...)
are pinned the same way in ``test_study.py``, the summary's in ``test_pipeline.py``."""

from __future__ import annotations

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codescape import analysis, optim, tasks
from codescape.analysis import structure
from codescape.analysis.chaos import _slope
from codescape.analysis.figures import bin_by_quality
from codescape.optim import guidance
from codescape.optim.covariance import bias, clip_factor, gradient_eigenpairs, pow2_scale
from codescape.optim.peers import _finite, _spread
from codescape.optim.pfo import resampling_probabilities, temperature
from codescape.study import definitions as sm
from codescape.study.summary.stability import unstable
from codescape.tasks.stability import EPS, EXACT, K, TOLERANCE, stability

KEY = jax.random.PRNGKey(0)


def close(a, b, tol=1e-6):
    np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=tol, atol=tol)


# ------------------------------------------------------------------ optim/guidance.py


def test_unit_agreement_and_drift_by_hand():
    G = jnp.asarray([[[3.0, 4.0], [0.0, 0.0]]])
    close(guidance.unit(G), [[[0.6, 0.8], [0.0, 0.0]]])  # a zero gradient stays zero
    # unit gradients (1, 0) and (0, 1): their mean (0.5, 0.5) is 1/sqrt(2) long
    close(guidance.agreement(jnp.asarray([[[2.0, 0.0], [0.0, 5.0]]])), [1 / math.sqrt(2)])
    # two agreeing gradients: agreement 1; grad_step 2, sigma 0.1, n = 2: 2 x 1 x 0.1 x sqrt(2) = 0.28284 long
    same = jnp.asarray([[[3.0, 4.0], [3.0, 4.0]]])
    d = guidance.drift(same, jnp.asarray([[1, 0]]), {"grad_step": 2.0, "sigma": 0.1}, 2)
    close(d, [[[-0.169706, -0.226274]] * 2])


def test_trust_weight_is_agreement_to_the_power_over_the_norms_tail():
    # norms 1 and 3 (median 2, tail 3 / 2 = 1.5), agreement 1/sqrt(2): w = (1/sqrt 2)^2 / 1.5 = 1/3
    G = jnp.asarray([[[1.0, 0.0], [0.0, 3.0]]])
    close(guidance.trust_weight(G, {"chaos_trust": 2.0}), [1 / 3])
    close(guidance.trust_weight(G, {"chaos_trust": 1.0}), [(1 / math.sqrt(2)) / 1.5])
    # one non-zero gradient of two: tail 1, and the zero one counts in the mean: agreement 0.5
    close(guidance.trust_weight(jnp.asarray([[[0.0, 2.0], [0.0, 0.0]]]), {"chaos_trust": 1.0}), [0.5])


def test_selection_covariance_learns_the_survivors_mean_square_offset_in_units_of_sigma():
    # evaluated at (0, 0) and (2, 0): mean (1, 0); both survivors at (2, 0): offset (1, 0) = (2, 0) sigmas
    X = jnp.asarray([[[0.0, 0.0], [2.0, 0.0]]])
    x_res = jnp.asarray([[[2.0, 0.0], [2.0, 0.0]]])
    # (1 - 0.5) (1, 1) + 0.5 (4, 0) = (2.5, 0.5), scaled to mean 1: (5/3, 1/3)
    close(guidance.selection_covariance(jnp.ones((1, 2)), X, x_res, 0.5, 0.5), [[5 / 3, 1 / 3]])
    # rate 1 forgets the old shape: y^2 = (4, 0) -> (2, 0)
    close(guidance.selection_covariance(jnp.ones((1, 2)), X, x_res, 0.5, 1.0), [[2.0, 0.0]])
    # offsets (+2, 0) and (0, -2) sigmas: mean squares (2, 2), where mean |y| would be (1, 1);
    # 0.5 (1.5, 0.5) + 0.5 (2, 2) = (1.75, 1.25), scaled to mean 1: (7/6, 5/6), not (1.25, 0.75)
    x_res = jnp.asarray([[[2.0, 0.0], [1.0, -1.0]]])
    close(guidance.selection_covariance(jnp.asarray([[1.5, 0.5]]), X, x_res, 0.5, 0.5), [[7 / 6, 5 / 6]])


def test_adam_moments_are_bias_corrected_by_the_power_of_the_step_count():
    m = v = jnp.zeros((1, 1, 1))
    count = jnp.zeros((1, 1), jnp.int32)
    idx = jnp.asarray([[0]])
    m, v, count, move = guidance.adam_moments(m, v, count, jnp.ones((1, 1, 1)), idx)
    close(move, [[[1.0]]], tol=1e-4)  # m^ / (sqrt(v^) + eps) with eps in float32
    m, v, count, move = guidance.adam_moments(m, v, count, jnp.full((1, 1, 1), 3.0), idx)
    # m = 0.9 x 0.1 + 0.1 x 3 = 0.39, v = 0.999 x 0.001 + 0.001 x 9 = 0.009999, t = 2:
    # (0.39 / 0.19) / sqrt(0.009999 / 0.001999) = 2.0526 / 2.2365 = 0.91778
    close(m, [[[0.39]]]) and close(v, [[[0.009999]]])
    assert count.tolist() == [[2]]
    close(move, [[[0.917781]]], tol=1e-5)
    assert guidance.ADAM_BETAS == (0.9, 0.999)


# ------------------------------------------------------------------ optim/covariance.py (Eqs. 3-5)


def test_eigenpairs_and_bias_of_a_diagonal_covariance():
    # G = diag(2, 1), P = 2: C = G^T G / 2 = diag(2, 0.5)
    lam, V = gradient_eigenpairs(jnp.asarray([[2.0, 0.0], [0.0, 1.0]]))
    close(lam, [2.0, 0.5])
    close(jnp.abs(V), np.eye(2))
    # Eq. 5: tr / n = 1.25, Lambda~ = (1.6, 0.4); eps adds to the mean eigenvalue
    close(bias(lam, jnp.eye(2), 2, 0.0), np.diag([1.6, 0.4]))
    close(bias(lam, jnp.eye(2), 2, 0.75), np.diag([1.0, 0.25]))
    close(bias(lam, jnp.eye(2), 4, 0.0), np.diag([3.2, 0.8]))  # the trace averaged over all n
    close(bias(lam, jnp.eye(2), 2, 0.0, sqrt=True), np.diag([math.sqrt(1.6), math.sqrt(0.4)]))


def test_clip_factor_and_the_power_of_two_scale():
    # norms 1, 2, 4 and a zero: median of the non-zero ones 2
    norm = jnp.asarray([1.0, 2.0, 4.0, 0.0]).reshape(1, 4, 1)
    close(clip_factor(norm).ravel(), [1.0, 1.0, 0.5, 1.0])
    close(pow2_scale(jnp.asarray([5.0, 1.0, 0.75, 0.0, jnp.inf])), [4.0, 1.0, 0.5, 1.0, 1.0])


# ------------------------------------------------------------------ optim/pfo.py


def test_temperature_and_resampling_probabilities_by_hand():
    assert float(temperature(2.0, 10.0, 5.0)) == pytest.approx(0.5)  # 1 / (1 + 5 x 2/10)
    assert float(temperature(0.0, 10.0, 5.0)) == 1.0
    # exp(-0 / 1) : exp(-ln 2 / 1) = 2 : 1
    close(resampling_probabilities(jnp.asarray([0.0, math.log(2)]), 1.0), [2 / 3, 1 / 3])
    close(resampling_probabilities(jnp.asarray([0.0, math.log(2)]), 0.5), [0.8, 0.2])  # tau halves: 4 : 1
    # standardised by the population std (2, not the variance 4): losses 1, 5 -> -1, +1 -> e : e^-1
    e2 = math.exp(2)
    close(resampling_probabilities(jnp.asarray([1.0, 5.0, jnp.inf]), 1.0, "standardize"), [e2 / (1 + e2), 1 / (1 + e2), 0.0])
    close(resampling_probabilities(jnp.asarray([jnp.nan, jnp.inf]), 1.0), [0.5, 0.5])  # no finite loss: uniform


def test_a_tells_diagnostics_read_the_covariance_as_the_analysis_does():
    algo = optim.make("gc-pfo", particles=2, population=2, iterations=10, sigma=0.1, cov_from="evaluated")
    s = algo.init(KEY, 2)
    X, s = algo.ask(KEY, s)
    X = jnp.zeros_like(X).at[0, 0].set(1.0)  # one coordinate on the bound of 4
    s = algo.tell(s, X, jnp.asarray([0.0, 0.0]), jnp.asarray([[2.0, 0.0], [0.0, 1.0]]))
    d = algo.diagnostics(s)
    # C = diag(2, 0.5): p = (0.8, 0.2), ED = exp(-(0.8 ln 0.8 + 0.2 ln 0.2)) = 1.64938; max Lambda~ = 2 / 1.25
    close(d["ed"], [1.649385], tol=1e-5)
    close(d["lam_max"], [1.6], tol=1e-5)
    assert float(d["frozen"][0]) == 0.0


def test_no_p2_keeps_the_top_k_falling_linearly_from_n_to_one():
    algo = optim.make("gc-pfo-no-p2", particles=2, population=2, iterations=4)
    state = SimpleNamespace(hp={"iterations": jnp.asarray(4.0)})
    lam = jnp.asarray([4.0, 3.0, 2.0, 1.0])
    kept = [np.count_nonzero(np.diag(algo.directions(lam, jnp.eye(4), i, state, 0.0))) for i in range(4)]
    assert kept == [4, 3, 2, 1]
    # at i = 1: (4, 3, 2, 0) over the mean of all four, 9 / 4
    close(np.diag(algo.directions(lam, jnp.eye(4), 1, state, 0.0)), [16 / 9, 4 / 3, 8 / 9, 0.0])
    p = optim.make("gc-pfo-no-p2", particles=2, population=2, iterations=4, k_from="particles")
    assert [np.count_nonzero(np.diag(p.directions(lam, jnp.eye(4), i, state, 0.0))) for i in (0, 3)] == [2, 1]


def test_no_p3_moves_half_of_each_region_in_morphology_and_half_in_control():
    algo = optim.make("gc-pfo-no-p3", particles=4, population=8, iterations=4, after=1)
    morph = np.array([True, True, False])
    s = algo.init(KEY, 3, morphology=morph)
    assert algo.step_mask(KEY, s, (2, 4, 3)).min() == 1.0  # before ``after``: every step whole
    s = s.__class__(**{**s.__dict__, "iteration": jnp.asarray(1)})
    mask = np.asarray(algo.step_mask(KEY, s, (2, 4, 3)))
    for region in mask:
        rows = {tuple(r) for r in region}
        assert rows == {(1.0, 1.0, 0.0), (0.0, 0.0, 1.0)}
        assert sum(tuple(r) == (1.0, 1.0, 0.0) for r in region) == 2  # P // 2 of each


# ------------------------------------------------------------------ optim/evolution.py, gradient.py, peers.py


def test_cma_es_starts_at_the_step_its_sigma_names():
    algo = optim.make("cma-es", sigma=0.3, population=512, iterations=2)
    s = algo.init(KEY, 200)
    assert float(s.es.std) == pytest.approx(0.3)
    X, _ = algo.ask(KEY, s)
    z = (np.asarray(X) - np.asarray(s.es.mean)) / 0.3  # C = I at the start: N(0, 1) per coordinate
    assert np.std(z) == pytest.approx(1.0, abs=0.01)
    assert np.all(np.abs(np.asarray(s.es.mean)) <= 0.5)  # the mean drawn from [-init_scale, init_scale]


def test_the_ga_mutates_by_sigma_and_keeps_no_elite():
    algo = optim.make("ga", sigma=0.25, population=400, iterations=3, bounds="evaluate-clipped")
    s = algo.init(KEY, 100)
    assert float(s.es.std) == pytest.approx(0.25)  # the state names its sigma from the start
    X0, s = algo.ask(KEY, s)
    assert np.std(np.asarray(X0) - np.asarray(X0).mean(0)) == pytest.approx(0.25, rel=0.02)
    s = algo.tell(s, X0, jnp.arange(400.0), jnp.zeros_like(X0))
    assert float(s.es.std) == pytest.approx(0.25)
    X1, _ = algo.ask(jax.random.PRNGKey(1), s)
    # each child is one parent of the best half plus sigma N(0, I): its nearest parent is about 0.25 x 10 away
    parents = np.asarray(X0)[:200]
    d = np.sqrt(((np.asarray(X1)[:, None] - parents[None]) ** 2).sum(-1)).min(1)
    assert np.median(d) == pytest.approx(2.5, rel=0.1) and d.min() > 0  # no child is an unmutated copy


def test_sgd_carries_momentum_and_adam_steps_by_its_rate():
    sgd = optim.make("sgd", learning_rate=0.1, population=1, iterations=3, bounds="evaluate-clipped")
    s = sgd.init(KEY, 1)
    x0 = float(s.x[0, 0])
    g = jnp.ones((1, 1))
    s = sgd.tell(s, s.x, jnp.zeros(1), g)
    s = sgd.tell(s, s.x, jnp.zeros(1), g)
    close(s.x[0, 0], x0 - 0.1 * 1.0 - 0.1 * 1.9)  # the second step: g + 0.9 x the first
    s = sgd.tell(s, s.x, jnp.asarray([jnp.nan]), g)  # a failed evaluation: no gradient, momentum only
    close(s.x[0, 0], x0 - 0.1 * (1.0 + 1.9 + 0.9 * 1.9))
    adam = optim.make("adam", learning_rate=0.01, population=1, iterations=3, bounds="evaluate-clipped")
    s = adam.init(KEY, 2)
    x0 = np.asarray(s.x)
    s = adam.tell(s, s.x, jnp.zeros(1), jnp.asarray([[100.0, -0.001]]))
    close(np.asarray(s.x) - x0, [[-0.01, 0.01]], tol=1e-5)  # Adam's first step: the rate, per coordinate


def test_a_peers_es_estimate_sees_a_failure_as_the_batchs_worst_loss():
    close(_finite(jnp.asarray([1.0, jnp.nan, 3.0, jnp.inf])), [1.0, 3.0, 3.0, 3.0])
    close(_finite(jnp.asarray([jnp.nan, jnp.nan])), [0.0, 0.0])
    assert _spread((1e-3, 1e-2, 1e-1, 1.0, 10.0), 3) == (1e-3, 1e-1, 10.0)


# ------------------------------------------------------------------ tasks/stability.py, study/summary/stability.py


class _Fixed:
    """A task whose float64 losses are given: the design's first, then its copies'."""

    name, dim, worst_loss = "fixed", 2, 100.0

    def __init__(self, losses):
        self.losses, self.seen = np.asarray(losses, float), None

    def confirm(self, X):
        self.seen = np.asarray(X)
        return self.losses


def test_stability_reports_the_median_lowest_and_highest_copy():
    t = _Fixed([5.0, 1.0, 2.0, 9.0, np.nan])
    st = stability(t, np.zeros(2), k=4, eps=0.5)
    # copies 1, 2, 9 and NaN (as +inf): median (2 + 9) / 2 = 5.5, not a mean (inf)
    assert (st.loss[0], st.median[0], st.low[0], st.high[0]) == (5.0, 5.5, 1.0, np.inf)
    assert st.diverged[0] and st.spread[0] == np.inf
    close(np.linalg.norm(t.seen[1:] - t.seen[0], axis=1), [0.5] * 4)  # each copy eps away
    t = _Fixed([5.0, 1.0, 2.0, 100.0])
    st = stability(t, np.zeros(2), k=3, eps=0.5)
    assert st.median[0] == 2.0 and st.diverged[0]  # at worst_loss: diverged
    assert (EPS, K, TOLERANCE, EXACT) == (1e-12, 16, 1e-6, 1e-9)


def test_a_design_is_marked_when_its_copies_spread_past_the_tolerance_or_one_diverged():
    row = {"diverged": False, "low": 1.0, "high": 1.0 + 0.9e-6}
    assert not unstable(row)
    assert unstable({**row, "high": 1.0 + 1.1e-6}) and unstable({**row, "diverged": True})
    assert unstable({**row, "high": math.inf})


# ------------------------------------------------------------------ analysis/


def test_spectrum_readings_by_hand():
    close(structure.explained_variance([6.0, 3.0, 1.0]), [0.6, 0.9, 1.0])
    assert structure.components_for([6.0, 3.0, 1.0]) == 2  # 90 % reached with the second
    assert structure.components_for([6.0, 3.0, 1.0], 0.95) == 3
    assert structure.effective_dimensionality([2.0, 0.5]) == pytest.approx(1.649385, rel=1e-6)
    assert structure.effective_dimensionality([1.0, 1.0, 1.0, 1.0, 0.0]) == pytest.approx(4.0)
    lam, V = structure.spectrum(structure.gradient_covariance([[2.0, 0.0], [0.0, 1.0]]))
    close(lam, [2.0, 0.5])


def test_contributions_average_each_gradients_rms_per_group():
    # gradient 1: morphology RMS sqrt((9 + 9) / 2) = 3, control RMS sqrt((16 + 0) / 2); gradient 2: 1 and 0
    G = [[3.0, 3.0, 4.0, 0.0], [1.0, 1.0, 0.0, 0.0]]
    m, c = structure.contributions(G, np.array([True, True, False, False]))
    rms_m, rms_c = 2.0, math.sqrt(8) / 2
    assert m == pytest.approx(rms_m / (rms_m + rms_c)) and c == pytest.approx(rms_c / (rms_m + rms_c))


def test_reweighted_readings_and_the_gradient_tail():
    G = np.array([[1.0, 0.0], [0.0, 2.0], [4.0, 0.0]])  # norms 1, 2, 4: median 2
    close(structure.reweighted(G, "clipped"), [[1.0, 0.0], [0.0, 2.0], [2.0, 0.0]])
    close(structure.reweighted(G, "unit"), [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    tail, share = structure.gradient_tail(G)
    assert tail == pytest.approx(2.0) and share == pytest.approx(16 / 21)


def test_the_exponent_is_the_slope_of_the_log_tangent_norm():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    assert _slope(t, 3.0 * np.exp(2.0 * t)) == pytest.approx(2.0)
    assert _slope(t, np.array([0.0, 1.0, math.e, 0.0])) == pytest.approx(2.0)  # zero tangents left out
    assert math.isnan(_slope(t, np.array([1.0, np.inf, 1.0, 1.0])))


def test_bins_of_quality_are_equal_width_with_population_std():
    c, m, s, n = bin_by_quality([0.0, 0.1, 0.9, 1.0, 0.45], [1.0, 3.0, 10.0, 20.0, 7.0], bins=2)
    close(c, [0.25, 0.75])
    close(m, [11 / 3, 15.0]) and close(s, [np.std([1.0, 3.0, 7.0]), 5.0])
    assert n.tolist() == [3, 2]


def test_a_regions_row_from_a_linear_loss_by_hand():
    # L = 3 x0 + 4 x1 + 0 x2: every gradient (3, 4, 0) in box units times the half-widths (here 1)
    space = tasks.DesignSpace(-np.ones(3), np.ones(3), [True, False, False])
    t = tasks.custom(lambda x: 3 * x[0] + 4 * x[1], space, name="linear")
    z = analysis.sample_region(t, np.zeros(3), 8, 0.1, KEY, chaos_directions=0)
    close(z["eigvals"], [25.0, 0.0, 0.0], tol=1e-5)
    assert z["effective_dimensionality"] == pytest.approx(1.0) and z["k90_raw"] == 1
    # morphology RMS 3, control RMS sqrt(16 / 2)
    assert z["morphology_contribution"] == pytest.approx(3 / (3 + math.sqrt(8)), rel=1e-5)
    X = np.clip(0.1 * np.asarray(jax.random.normal(KEY, (8, 3))), -1, 1)
    L = 3 * X[:, 0] + 4 * X[:, 1]
    assert z["quality"] == pytest.approx(-L.min(), abs=1e-6) and z["mean_loss"] == pytest.approx(L.mean(), abs=1e-6)


# ------------------------------------------------------------------ study/definitions.py


def test_block_bootstrap_draws_blocks_of_the_cube_root_and_needs_ten_regions():
    # n = 27: blocks of round(27 ** (1/3)) = 3 consecutive indices with starts uniform in 0 .. 24
    lo, hi = sm.block_bootstrap(27, lambda idx: float(idx[0]), n_boot=4000)
    assert lo == pytest.approx(0.0, abs=1.0) and 23.0 <= hi <= 24.0
    assert sm.block_bootstrap(27, lambda idx: float(idx[1] - idx[0]), n_boot=200) == (1.0, 1.0)
    assert sm.block_bootstrap(27, lambda idx: float(len(idx)), n_boot=50) == (27.0, 27.0)  # cut to n
    assert all(math.isnan(v) for v in sm.block_bootstrap(9, lambda idx: 1.0))  # below MIN_REGIONS = 10
    assert sm.block_bootstrap(10, lambda idx: 1.0, n_boot=20) == (1.0, 1.0)
    # the 95 % interval: the 2.5th and 97.5th percentiles of the resamples (starts 0 .. 99 with
    # block 1: 2.5 and 96.5, each within 0.6 at 4,000 resamples; a 90 % interval would give 5 and 94)
    lo, hi = sm.block_bootstrap(100, lambda idx: float(idx[0]), n_boot=4000, block=1)
    assert lo == pytest.approx(2.5, abs=1.0) and hi == pytest.approx(96.5, abs=1.0)


def test_a_verdict_holds_only_when_the_whole_interval_lies_on_the_patterns_side():
    assert sm.verdict((0.1, 0.3)) == "holds" and sm.verdict((-0.3, -0.1)) == "does not hold"
    assert sm.verdict((-0.1, 0.1)) == "inconclusive" and sm.verdict((math.nan, 1.0)) == "inconclusive"
    assert sm.verdict((5.0, 8.0), 8.4, holds_above=False) == "holds"
    assert sm.verdict((5.0, 9.0), 8.4, holds_above=False) == "inconclusive"
    assert sm.verdict((9.0, 12.0), 8.4, holds_above=False) == "does not hold"


def test_improvement_divides_by_the_size_of_l_init_and_efficiency_takes_the_median():
    assert sm.improvement(-2.0, -3.0) == pytest.approx(0.5)  # a negative L_init: still an improvement
    assert sm.improvement(4.0, 1.0) == pytest.approx(0.75)
    curves = [[(10, 5.0), (20, 1.0)], [(10, 0.5)], [(10, 5.0), (90, 0.9)], [(10, 5.0), (100, 2.0)]]
    eff = sm.efficiency_factor(curves, target=1.0, budget=100)
    assert eff["factors"] == [0.2, 0.1, 0.9, None] and eff["reached"] == 3 and eff["runs"] == 4
    assert eff["median"] == pytest.approx(0.2) and eff["max_factor"] == pytest.approx(1.0)  # the mean would be 0.4


def test_pattern_one_holds_below_a_tenth_of_the_dimensions_and_three_reads_the_balance():
    q = np.linspace(0, 1, 20)

    def rows(k90, morph):
        return [{"quality": qi, "k90_raw": k90, "ed_raw": qi, "morphology_raw": m} for qi, m in zip(q, morph)]

    morph = np.where(q < 0.5, 0.1, 0.4)  # lowest bin 0.1, highest 0.4
    p = sm.patterns(rows(8.0, morph), bins=2, dim=84, n_boot=100)
    assert p["verdict"]["1"] == "holds"  # 8 < 0.1 x 84 = 8.4
    assert sm.patterns(rows(9.0, morph), bins=2, dim=84, n_boot=100)["verdict"]["1"] == "does not hold"
    assert (p["morph_low"], p["morph_high"]) == pytest.approx((0.1, 0.4))
    assert p["morph_balance"] == pytest.approx(abs(0.1 - 0.5) - abs(0.4 - 0.5))  # 0.3: the best bin nearer 50/50
    assert p["ed_slope"] == pytest.approx(1.0) and p["ed_median"] == pytest.approx(0.5)
    # the interval of pattern 1 is the bootstrap of the median: two outliers of 12 do not move it
    k90 = np.where(np.isin(np.arange(12), (3, 8)), 1000.0, 1.0)
    few = [{"quality": qi, "k90_raw": k, "ed_raw": qi, "morphology_raw": 0.5} for qi, k in zip(q[:12], k90)]
    p = sm.patterns(few, bins=2, dim=84, n_boot=200)
    assert p["k90_ci"] == (1.0, 1.0) and p["k90_median"] == 1.0 and p["verdict"]["1"] == "holds"


def test_spearman_averages_tied_ranks_and_selection_reports_the_population_std():
    # ranks (1, 2.5, 2.5, 4) against (1, 2, 3, 4): rho = 0.948683
    assert sm.spearman([1, 2, 2, 3], [1, 2, 3, 4]) == pytest.approx(0.9486833, rel=1e-6)
    assert math.isnan(sm.spearman([1, 2], [1, 2]))  # fewer than three pairs
    rows = [{"task": "t", "algo": "a", "hparams": {}, "population": 1, "seed": s, "best_loss": L}
            for s, L in enumerate([1.0, 2.0, 6.0])]
    best = sm.select_best(rows)[("t", "a")]
    assert best["mean"] == 3.0 and best["std"] == pytest.approx(math.sqrt(14 / 3))


def test_the_converged_step_rule_on_hand_made_losses():
    """A step holds when the median change a step four times finer is at most 2% and no design
    moves by more than 10% unless its spread marks it chaotic; the converged step is the largest
    that holds, else the one where most designs stay within 2%."""
    from codescape.study import convergence as cv

    assert (cv.MEDIAN_TOL, cv.MAX_TOL, cv.FINER) == (0.02, 0.10, 4)
    assert cv.change(-1.0, -0.97) == pytest.approx(0.03) and cv.change(-0.5, -0.55) == pytest.approx(0.1)
    assert cv.change(0.0, 0.0) == 0.0 and cv.change(0.0, 1e-9) == math.inf and cv.change(-1.0, math.nan) == math.inf
    # changes 1%, 1.5%, 3%: median 1.5% holds; a fourth design at 30% that is not chaotic breaks it
    ok = cv.step_verdict([-1.0, -1.0, -1.0], [-0.99, -1.015, -0.97], [False] * 3)
    assert ok["median"] == pytest.approx(0.015) and ok["within"] == 2 and ok["holds"] and not ok["outliers"]
    bad = cv.step_verdict([-1.0, -1.0, -1.0, -1.0, -1.0], [-0.99, -1.015, -0.97, -0.7, -1.0], [False] * 5)
    assert bad["median"] == pytest.approx(0.015) and bad["outliers"] == [3] and not bad["holds"]
    chaos = cv.step_verdict([-1.0, -1.0, -1.0, -1.0, -1.0], [-0.99, -1.015, -0.97, -0.7, -1.0],
                            [False, False, False, True, False])
    assert chaos["holds"] and not chaos["outliers"]  # the chaotic design may move
    # every change 2.5% (median over 2%): no design is an outlier, the step does not hold
    assert not cv.step_verdict([-1.0] * 3, [-0.975] * 3, [False] * 3)["holds"]
    with pytest.raises(ValueError, match="one loss, finer loss and chaos mark per design"):
        cv.step_verdict([-1.0], [-1.0, -1.0], [False])
    # dt / 2 and dt / 4 hold: dt / 2 is the converged step (the cheaper one)
    assert cv.converged_step({1: bad, 2: chaos, 4: ok}) == {"factor": 2, "holds": True}
    # none holds: the most designs within 2% (dt: 3 of 5; dt / 2: 2 of 3; dt / 4: 2 of 3, the tie goes to dt / 2)
    none = {1: bad, 2: {**ok, "holds": False}, 4: {**ok, "holds": False}}
    assert cv.converged_step(none) == {"factor": 2, "holds": False}
    assert cv.converged_step({1: bad, 2: {**bad, "within": 1}}) == {"factor": 1, "holds": False}
