"""Numbers a run reports are true: confirmed bests, diagnostics, and the review's fixes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks
from codescape.optim.archive import Archive, confirmation_points


def _f(X):
    target = jnp.linspace(-0.4, 0.4, X.shape[-1])
    return jnp.sum((X - target) ** 2, axis=-1)


class NoisyTask(tasks.Task):
    """A known loss plus noise that only batches see: batched evaluation is optimistic
    by up to 0.3 (as float32 rounding under chaos is), a design alone is exact."""

    def __init__(self, n=5):
        self.space = tasks.DesignSpace(-np.ones(n), np.ones(n), np.arange(n) < 2)
        self.name = "noisy"
        self.info = tasks.TaskInfo(population=50)

    def _batch_loss(self, X):
        noise = 0.3 * jnp.abs(jnp.sin(1e4 * jnp.sum(X, axis=1))) * (X.shape[0] > 1)
        return _f(X) - noise


def test_confirmed_best_is_the_noise_free_loss_and_as_found_is_optimistic(tmp_path):
    task = NoisyTask()
    res = cs.optimize(task, "pfo", budget=1000, seed=0, out=tmp_path / "r")
    assert res.precision == "float64"
    exact = float(_f(jnp.asarray(res.best_x, jnp.float64)[None])[0]) if jax.config.jax_enable_x64 else None
    want = float(np.sum((res.best_x - np.linspace(-0.4, 0.4, 5)) ** 2))
    assert res.best_loss == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert exact is None or exact == pytest.approx(res.best_loss)
    assert res.found_best_loss < res.best_loss - 0.05  # the winner's curse, seen
    assert res.found_loss <= res.best_loss
    z = cs.io.load_npz(tmp_path / "r" / "best.npz")
    assert float(z["loss"]) == res.best_loss and str(z["precision"]) == "float64"
    np.testing.assert_array_equal(z["x"], res.best_x)
    # the public path: codescape.confirm
    np.testing.assert_allclose(cs.confirm(task, res.best_x[None]), [want], rtol=1e-12)
    # the history has a confirmed best-so-far at >= 10 log-spaced points and at the end
    conf = res.column("confirmed_best_loss").astype(float)
    assert np.isfinite(conf).sum() >= 10 and np.isfinite(conf[-1]) and conf[-1] == res.best_loss
    assert np.all(np.diff(conf[np.isfinite(conf)]) <= 0)


def test_confirm_is_independent_of_batch_shape_and_float64():
    task = tasks.make("locomotion_84", steps=150)
    X = np.random.default_rng(1).uniform(-1, 1, (5, task.dim))
    a = cs.confirm(task, X)
    b = np.concatenate([cs.confirm(task, X[:2]), cs.confirm(task, X[2:])])
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float64
    with jax.enable_x64(True):
        loss = jax.jit(task.loss)  # one design at a time
        ref = np.array([float(loss(jnp.asarray(x, jnp.float64))) for x in X])
    np.testing.assert_allclose(a, ref, rtol=1e-12)


def test_confirm_is_the_float64_model_with_the_exact_sine_on_a_sensitive_gait():
    """A design from the archive of a GC-PFO run (the main job's) whose float64 loss moved by
    3e-3 when float64 used the float32 sine polynomial: confirm() is the model itself."""
    from pathlib import Path

    x = np.load(Path(__file__).parent / "data" / "gait_locomotion_84.npy")
    got = cs.confirm(tasks.make("locomotion_84"), x[None])[0]
    with jax.enable_x64(True):
        want = float(tasks.make("locomotion_84", fast_sin=False).loss(jnp.asarray(x)))
    assert got < -0.5  # a good gait
    assert abs(got - want) <= 1e-9, (got, want)


def test_archive_keeps_k_best_distinct_and_confirmation_points():
    a = Archive(3, 2)
    a.add(np.array([[0, 0], [1, 1], [0, 0], [2, 2.0]]), np.array([1.0, 0.5, 1.0, np.nan]))
    a.add(np.array([[3, 3], [1, 1.0]]), np.array([0.1, 0.5]))
    np.testing.assert_array_equal(a.found, [0.1, 0.5, 1.0])
    np.testing.assert_array_equal(a.X, [[3, 3], [1, 1], [0, 0]])
    pts = confirmation_points(250, 25_000)
    assert len(pts) >= 10 and pts[0] == 250 and pts[-1] == 25_000 and pts == sorted(pts)


def test_a_run_without_a_finite_loss_says_so(tmp_path):
    space = tasks.DesignSpace(-np.ones(3), np.ones(3), [True, False, False])
    t = tasks.custom(lambda x: jnp.nan * jnp.sum(x), space, name="never")
    res = cs.optimize(t, "cma-es", budget=200, seed=0, population=50, out=tmp_path / "r")
    assert np.all(np.isnan(res.best_x)) and res.best_loss == np.inf
    z = cs.io.load_npz(tmp_path / "r" / "best.npz")
    assert np.all(np.isnan(z["x"])) and float(z["loss"]) == np.inf


def test_resume_refuses_any_changed_setting(tmp_path):
    task = tasks.make("locomotion_84", steps=20)
    out = tmp_path / "r"
    cs.optimize(task, "gc-pfo", budget=200, seed=0, population=100, out=out)
    for change in (dict(sigma=0.3), dict(patience=3, restarts=True), dict(kappa=1.0)):
        with pytest.raises(ValueError, match="differing: .*" + list(change)[0]):
            cs.optimize(task, "gc-pfo", budget=200, seed=0, population=100, out=out, resume=True, **change)
    with pytest.raises(ValueError, match="task_config"):
        cs.optimize(tasks.make("locomotion_84", steps=21), "gc-pfo", budget=200, seed=0, population=100, out=out,
                    resume=True)


def test_no_p3_needs_a_morphology_mask():
    a = optim.make("gc-pfo-no-p3", population=100)
    with pytest.raises(ValueError, match="morphology mask"):
        a.init(jax.random.PRNGKey(0), 10)
    with pytest.raises(ValueError, match="both morphology and control"):
        a.init(jax.random.PRNGKey(0), 4, morphology=np.ones(4, bool))


def test_diagnostics_on_a_rank_one_gradient_field():
    n, P, R = 12, 20, 2
    u = np.zeros(n, np.float32)
    u[3] = 1.0
    a = optim.make("gc-pfo", population=P * R, particles=P, iterations=10, bounds="evaluate-clipped")
    state = a.init(jax.random.PRNGKey(0), n)
    X = jnp.asarray(np.random.default_rng(0).uniform(-0.5, 0.5, (P * R, n)), jnp.float32)
    G = 2 * (X @ u)[:, None] * u[None]  # the gradient of (u . x)^2: rank one
    L = (X @ u) ** 2
    new = optim.jitted(a, "tell")(state, X, L, G)
    d = {k: np.asarray(v) for k, v in a.diagnostics(new).items()}
    np.testing.assert_allclose(d["ed"], 1.0, rtol=1e-5)
    np.testing.assert_allclose(d["lam_max"], n, rtol=1e-4)
    assert np.all(d["survivors"] >= 1) and np.all(d["survivors"] <= P) and np.all(d["frozen"] == 0)
    # every step lies along u: each new particle differs from one of its region's particles only in u
    Xr, newr = np.asarray(X).reshape(R, P, n), np.asarray(new.x).reshape(R, P, n)
    off = np.ones(n, bool)
    off[3] = False
    for r in range(R):
        gap = np.abs(newr[r][:, None, off] - Xr[r][None, :, off]).max(axis=2)  # (new, old)
        assert np.all(gap.min(axis=1) < 1e-6)
    assert np.abs(newr - Xr)[..., 3].max() > 1e-3  # and they do move along u


def test_frozen_regions_are_counted_and_isotropic_fallback_moves_them():
    n, P = 6, 10
    X = jnp.zeros((P, n)) + 0.1
    L, G = jnp.zeros(P), jnp.zeros((P, n))
    for zero_grad, moves in (("keep", False), ("isotropic", True)):
        a = optim.make("gc-pfo", population=P, particles=P, iterations=5, zero_grad=zero_grad)
        new = optim.jitted(a, "tell")(a.init(jax.random.PRNGKey(0), n), X, L, G)
        assert float(a.diagnostics(new)["frozen"][0]) == 1.0
        assert bool(np.any(np.abs(np.asarray(new.x) - 0.1) > 1e-3)) == moves


def test_run_history_and_region_table_carry_diagnostics(tmp_path):
    task = tasks.make("locomotion_84", steps=30)
    res = cs.optimize(task, "gc-pfo", budget=300, seed=0, population=100, out=tmp_path / "r")
    last = res.history[-1]
    for k in ("survivors", "ed", "lam_max", "step_rms", "on_bounds", "diverged", "frozen"):
        assert np.isfinite(last[k]), k
    rows = cs.io.read_table(tmp_path / "r" / "diagnostics.csv")
    assert len(rows) == 3 * 2 and {r["region"] for r in rows} == {0, 1}


def test_the_box_clip_passes_the_one_sided_derivative_at_the_bounds(x64):
    task = tasks.make("locomotion_84", steps=60)
    x = np.random.default_rng(2).uniform(-0.5, 0.5, task.dim)
    i = 0  # the rest length of spring 0, on its upper bound
    x[i] = 1.0
    g = np.asarray(jax.jit(jax.grad(task.loss))(jnp.asarray(x)))
    h = 1e-6
    xm = x.copy()
    xm[i] -= h
    loss = jax.jit(task.loss)
    one_sided = (float(loss(jnp.asarray(x))) - float(loss(jnp.asarray(xm)))) / h
    assert g[i] == pytest.approx(one_sided, rel=1e-4, abs=1e-8)
    assert abs(one_sided) > 1e-6


def _smooth_task():
    n = 8
    space = tasks.DesignSpace(-np.ones(n), np.ones(n), np.arange(n) < 4)
    target = jnp.linspace(-0.5, 0.5, n)
    return tasks.custom(lambda x: jnp.sum((x - target) ** 2) + 0.1 * jnp.sum(jnp.sin(5 * x)), space, name="smooth",
                        info=tasks.TaskInfo(population=100))


@pytest.mark.parametrize("algo, restarts", [("gc-pfo", False), ("pfo", True), ("adam", True), ("cma-es", False)])
def test_compiled_loop_equals_step_by_step(algo, restarts):
    task = _smooth_task()
    kw = dict(budget=1200, seed=5, restarts=restarts, patience=2, max_restart_iterations=4)
    step = cs.optimize(task, algo, compiled_loop=False, **kw)
    comp = cs.optimize(task, algo, compiled_loop=True, **kw)
    assert comp.column("restart").tolist() == step.column("restart").tolist()
    if algo == "cma-es":  # evosax's update compiles differently inside the larger program: round-off
        # differences (1e-6), which CMA-ES's own dynamics then grow (1e-4 by iteration 12)
        a, b = comp.column("iter_best_loss"), step.column("iter_best_loss")
        np.testing.assert_allclose(a[:8], b[:8], atol=1e-5)
        np.testing.assert_allclose(a, b, atol=1e-3)
    else:
        assert comp.column("iter_best_loss").tolist() == step.column("iter_best_loss").tolist()
        np.testing.assert_array_equal(comp.best_x, step.best_x)
        assert comp.best_loss == step.best_loss


def test_compiled_run_killed_resumes_bit_identically(tmp_path):
    task = tasks.make("locomotion_84", steps=40)
    kw = dict(budget=900, seed=2, population=100, checkpoint_every=2)
    full = cs.optimize(task, "gc-pfo", **kw)
    out = tmp_path / "r"
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, "gc-pfo", out=out, stop_after=5, **kw)
    resumed = cs.optimize(task, "gc-pfo", out=out, resume=True, **kw)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    np.testing.assert_array_equal(resumed.best_x, full.best_x)
    assert resumed.best_loss == full.best_loss


def test_optimize_many_equals_the_single_runs():
    task = _smooth_task()
    many = cs.optimize_many(task, "gc-pfo", seeds=[0, 1, 2], hparams={"sigma": [0.1, 0.3]}, budget=600)
    assert len(many) == 6
    i = 0
    for sigma in (0.1, 0.3):
        for seed in (0, 1, 2):
            one = cs.optimize(task, "gc-pfo", budget=600, seed=seed, sigma=sigma)
            m = many[i]
            assert m.algorithm.sigma == sigma and m.config["seed"] == seed
            # the same path up to float32 batch effects (one shared evaluation batch): they
            # grow over the iterations, to 1.9e-6 by the sixth on an AMD EPYC (AVX2)
            np.testing.assert_allclose(m.column("iter_best_loss"), one.column("iter_best_loss"), atol=1e-5)
            assert m.best_loss == pytest.approx(one.best_loss, abs=1e-5)
            i += 1
    with pytest.raises(ValueError, match="numeric hyperparameters only"):
        cs.optimize_many(task, "gc-pfo", seeds=[0], hparams={"cov_from": ["evaluated"]}, budget=200)
