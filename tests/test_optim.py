"""Optimisers: the paper's equations, subspace structure, behaviour on a task, robustness, resumption."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim, tasks
from codescape.optim.pfo import bias, gradient_eigenpairs, resampling_probabilities, temperature

from conftest import assert_close


def test_names():
    assert optim.names() == ["gc-pfo", "pfo", "gc-pfo-no-p2", "gc-pfo-no-p3", "gc-pfo+", "gc-pfo++", "sgd", "adam", "cma-es", "ga",
                             "guided-es", "sep-cma-es", "asebo"]


def test_temperature_schedule():
    assert float(temperature(0, 100, 5.0)) == 1.0
    assert float(temperature(50, 100, 5.0)) == pytest.approx(1 / 3.5)
    assert float(temperature(100, 100, 5.0)) == pytest.approx(1 / 6)
    assert float(temperature(70, 100, 0.0)) == 1.0


def test_resampling_probabilities_hand_made():
    L = jnp.array([[0.0, 1.0, 2.0, jnp.nan]])
    p = np.asarray(resampling_probabilities(L, 0.5))
    w = np.exp(-np.array([0.0, 1.0, 2.0]) / 0.5)
    np.testing.assert_allclose(p[0, :3], w / w.sum(), rtol=1e-6)
    assert p[0, 3] == 0.0
    # a region where everything failed is uniform
    p = np.asarray(resampling_probabilities(jnp.full((1, 4), jnp.inf), 0.5))
    np.testing.assert_allclose(p, 0.25)
    # standardised: invariant to shifting and scaling the losses
    L = jnp.array([[3.0, 5.0, 4.0, 10.0]])
    a = resampling_probabilities(L, 0.7, "standardize")
    b = resampling_probabilities(100 * L - 7, 0.7, "standardize")
    assert_close(a, b)


def test_bias_and_cheap_eigenpairs_equal_those_of_C(x64, rng):
    P, n = 6, 10
    G = rng.normal(size=(P, n)) * np.linspace(3, 0.1, n)
    C = G.T @ G / P  # Eq. (covariance)
    lam_full, V_full = np.linalg.eigh(C)
    lam_full, V_full = lam_full[::-1], V_full[:, ::-1]
    lam, V = map(np.asarray, gradient_eigenpairs(jnp.asarray(G)))
    assert lam.shape == (P,) and V.shape == (n, P)
    np.testing.assert_allclose(lam, lam_full[:P], rtol=1e-10)
    np.testing.assert_allclose(lam_full[P:], 0, atol=1e-12)  # rank <= P
    np.testing.assert_allclose(np.abs(np.sum(V * V_full[:, :P], axis=0)), 1, atol=1e-9)
    eps = 1e-8
    beta = np.asarray(bias(jnp.asarray(lam), jnp.asarray(V), n, eps))
    want = V * (lam / (lam_full.sum() / n + eps))  # Eq. (bias): V Lambda / (tr(Lambda)/n + eps)
    np.testing.assert_allclose(beta, want, rtol=1e-10)
    # the perturbation covariance sigma^2 beta beta^T = sigma^2 V Lambda~^2 V^T
    lt = lam / (lam.sum() / n + eps)
    np.testing.assert_allclose(beta @ beta.T, V @ np.diag(lt**2) @ V.T, atol=1e-10)


def _subspace_problem(rng, n=100, k=3):
    Q, _ = np.linalg.qr(rng.normal(size=(n, k)))
    scales = np.array([3.0, 1.0, 0.3])

    def loss(x):
        z = jnp.asarray(Q.T, x.dtype) @ x
        return jnp.sum(jnp.asarray(scales, x.dtype) * jnp.sin(2.0 * z) + z**2)

    return Q, loss


@pytest.mark.parametrize("algo", ["gc-pfo", "pfo"])
def test_perturbations_lie_in_gradient_subspace(algo, rng):
    n, P, R = 100, 50, 80
    Q, loss = _subspace_problem(rng, n)
    # cov_from="evaluated": every region then sees the same gradient set, so one beta
    a = optim.make(algo, population=P * R, particles=P, iterations=10, bounds="evaluate-clipped", sigma=0.2,
                   cov_from="evaluated")
    state = a.init(jax.random.PRNGKey(0), n)
    # every particle of every region at x0, so resampling cannot move anything;
    # the gradients are those of P points around x0 (the same set in every region)
    x0 = rng.uniform(-0.3, 0.3, n).astype(np.float32)
    pts = x0 + 0.2 * rng.normal(size=(P, n)).astype(np.float32)
    G1 = np.asarray(jax.vmap(jax.grad(loss))(jnp.asarray(pts)))
    X = jnp.asarray(np.tile(x0, (R * P, 1)))
    G = jnp.asarray(np.tile(G1, (R, 1)))
    L = jnp.asarray(np.tile(np.asarray(jax.vmap(loss)(jnp.asarray(pts))), R))
    new = optim.jitted(a, "tell")(state, X, L, G if a.uses_grad else None)
    steps = np.asarray(new.x).reshape(-1, n) - x0
    cov = steps.T @ steps / steps.shape[0]
    if algo == "gc-pfo":
        orth = steps - (steps @ Q) @ Q.T
        assert np.linalg.norm(orth) / np.linalg.norm(steps) < 1e-5
        lam, V = gradient_eigenpairs(jnp.asarray(G1, jnp.float64) if jax.config.jax_enable_x64 else jnp.asarray(G1))
        lam, V = np.asarray(lam), np.asarray(V)
        lt = lam / (lam.sum() / n + 1e-8)
        want = 0.04 * (V * lt**2) @ V.T
        sub = Q.T @ cov @ Q
        np.testing.assert_allclose(sub, Q.T @ want @ Q, rtol=0.1, atol=0.02 * np.abs(Q.T @ want @ Q).max())
    else:
        np.testing.assert_allclose(np.diag(cov), 0.04, rtol=0.1)
        off = cov - np.diag(np.diag(cov))
        assert np.abs(off).max() < 0.01


SHORT = dict(steps=100)


@pytest.mark.parametrize("algo", optim.names())
def test_every_algorithm_lowers_the_loss(algo):
    task = tasks.make("locomotion_84", **SHORT)
    hp = {"learning_rate": 0.05} if algo in ("sgd", "adam") else {}
    # the step loop: one evaluation program serves every algorithm (each algorithm's compiled loop
    # runs in test_registry's sweep, and equals the step loop in test_confirm)
    res = cs.optimize(task, algo, budget=700, seed=1, population=100, compiled_loop=False, **hp)
    assert len(res.history) == 7 and res.evaluations == 700
    assert res.best_loss < res.history[0]["best_loss"]
    assert res.best_loss == pytest.approx(float(task.batch_loss(jnp.asarray(res.best_x, jnp.float32)[None])[0]), abs=1e-5)
    assert np.all(np.abs(res.best_x) <= 1)


def _nan_loss(x):  # NaN (with NaN gradients) in half the box, which is also where it would be lowest
    return jnp.where(x[0] > 0.0, jnp.nan * x[0], jnp.sum((x - 0.5) ** 2))


@pytest.mark.parametrize("algo", optim.names())
def test_nan_and_diverged_never_best(algo):
    space = tasks.DesignSpace(-np.ones(8), np.ones(8), [True] * 4 + [False] * 4)
    t = tasks.custom(_nan_loss, space, name="nanny")
    res = cs.optimize(t, algo, budget=500, seed=0, population=100)
    assert np.isfinite(res.best_loss) and res.best_x[0] <= 0.0, algo
    leaves = jax.tree_util.tree_leaves(res.state)
    # no NaN anywhere in the state (a failed fitness may be stored as +inf: worst)
    assert not any(np.any(np.isnan(np.asarray(l))) for l in leaves if jnp.issubdtype(l.dtype, jnp.floating)), algo


def test_where_every_design_diverges_the_worst_loss_is_best_and_the_state_stays_finite():
    task = tasks.make("locomotion_84", steps=40, dt=0.02)  # diverges within its first steps (test_locomotion)
    res = cs.optimize(task, "gc-pfo", budget=200, seed=0, population=100)
    assert res.best_loss == task.worst_loss
    assert np.all(np.isfinite(np.asarray(res.state.x)))


def test_covariance_ignores_failed_particles(rng):
    n, P = 20, 10
    a = optim.make("gc-pfo", population=P, particles=P, iterations=5, bounds="evaluate-clipped", cov_from="evaluated")
    state = a.init(jax.random.PRNGKey(0), n)
    X = jnp.zeros((P, n))
    G = jnp.asarray(rng.normal(size=(P, n)), jnp.float32)
    L = jnp.zeros(P)
    bad_L = L.at[3].set(jnp.nan)
    bad_G = G.at[3].set(jnp.nan)
    s1 = optim.jitted(a, "tell")(state, X, bad_L, bad_G)
    assert np.all(np.isfinite(np.asarray(s1.x)))
    s2 = optim.jitted(a, "tell")(state, X, bad_L, G.at[3].set(0.0))
    assert_close(s1.x, s2.x)


def test_same_seed_same_result():
    task = tasks.make("locomotion_84", **SHORT)
    a = cs.optimize(task, "gc-pfo", budget=300, seed=3, population=100)
    b = cs.optimize(task, "gc-pfo", budget=300, seed=3, population=100)
    c = cs.optimize(task, "gc-pfo", budget=300, seed=4, population=100)
    np.testing.assert_array_equal(a.best_x, b.best_x)
    assert a.column("iter_mean_loss").tolist() == b.column("iter_mean_loss").tolist()
    assert a.column("iter_mean_loss").tolist() != c.column("iter_mean_loss").tolist()


@pytest.mark.parametrize("algo, restarts", [("gc-pfo", False), ("cma-es", True), ("ga", False), ("adam", True)])
def test_resume_after_kill_equals_uninterrupted(tmp_path, algo, restarts):
    task = tasks.make("locomotion_84", steps=60)
    # one chunk length for the three runs: one compiled program
    kw = dict(budget=900, seed=5, population=100, restarts=restarts, patience=2, max_restart_iterations=4,
              checkpoint_every=2)
    full = cs.optimize(task, algo, **kw)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, algo, out=out, stop_after=5, **kw)
    assert (out / "checkpoint.npz").exists() and (out / "config.json").exists()
    resumed = cs.optimize(task, algo, out=out, resume=True, **kw)
    assert resumed.evaluations == full.evaluations == 900
    np.testing.assert_array_equal(resumed.best_x, full.best_x)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    assert resumed.column("restart").tolist() == full.column("restart").tolist()
    z = cs.io.load_npz(out / "best.npz")
    np.testing.assert_array_equal(z["x"], full.best_x)
    rows = cs.io.read_table(out / "history.csv")
    assert len(rows) == 9 and rows[-1]["evaluations"] == 900


def test_a_kill_inside_a_checkpoint_write_leaves_a_whole_checkpoint(tmp_path, monkeypatch):
    """The kill lands just after the checkpoint file is replaced, before the history and the
    best design are rewritten: the run resumes from the new checkpoint to the uninterrupted
    result (arrays and metadata are one file, so they cannot be from different saves)."""
    task = tasks.make("locomotion_84", steps=40)
    kw = dict(budget=700, seed=3, population=100, checkpoint_every=2)
    full = cs.optimize(task, "cma-es", **kw)
    out = tmp_path / "run"
    write, saves = cs.io.atomic_write, []

    def killed_after_the_second_checkpoint(path, data):
        write(path, data)
        saves.append(Path(path).name)
        if saves.count("checkpoint.npz") == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(cs.io, "atomic_write", killed_after_the_second_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, "cma-es", out=out, **kw)
    monkeypatch.undo()
    assert saves[-1] == "checkpoint.npz" and not (out / "checkpoint.json").exists()
    assert cs.runs.RunDir(out).checkpoint_meta()["stamp"] == 4
    resumed = cs.optimize(task, "cma-es", out=out, resume=True, **kw)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    np.testing.assert_array_equal(resumed.best_x, full.best_x)


def test_a_checkpoint_of_older_code_resumes_the_same(tmp_path):
    """Older code kept GC-PFO's planned iterations and readings in the compiled program, so
    its checkpoints lack those leaves of the state: they come from the configuration at the
    checkpoint's restart."""
    space = tasks.DesignSpace(-np.ones(6), np.ones(6), np.arange(6) < 3)
    task = tasks.custom(lambda x: jnp.sum(jnp.sin(3 * x) + x**2), space, name="bumpy")
    kw = dict(budget=800, seed=5, population=100, restarts=True, patience=1, max_restart_iterations=3,
              loss_scaling="standardize", checkpoint_every=2)
    full = cs.optimize(task, "gc-pfo", **kw)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        cs.optimize(task, "gc-pfo", out=out, stop_after=5, **kw)
    z = cs.io.load_npz(out / "checkpoint.npz")
    from codescape.optim.pfo import SWITCHES

    newer = [f"tree.hp['{n}']" for n in ("iterations", *(name for _, _, name in SWITCHES))]
    assert all(k in z for k in newer)
    meta = json.loads(str(z.pop("_meta")))  # and it wrote two files, matched by a stamp
    assert meta["restart_idx"] >= 1
    cs.io.save_npz(out / "checkpoint.npz", _stamp=meta["stamp"], **{k: v for k, v in z.items() if k not in newer})
    cs.io.save_json(out / "checkpoint.json", meta)
    resumed = cs.optimize(task, "gc-pfo", out=out, resume=True, **kw)
    assert resumed.column("iter_best_loss").tolist() == full.column("iter_best_loss").tolist()
    assert resumed.column("restart").tolist() == full.column("restart").tolist()
    np.testing.assert_array_equal(resumed.best_x, full.best_x)


def test_restarts_happen():
    task = tasks.make("locomotion_84", steps=40)
    res = cs.optimize(task, "pfo", budget=1000, seed=0, population=100, restarts=True, max_restart_iterations=3)
    assert res.column("restart").tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3]


def test_bad_input():
    task = tasks.make("locomotion_84", steps=20)
    with pytest.raises(ValueError, match="sigma must be > 0"):
        cs.optimize(task, "gc-pfo", budget=500, sigma=0.0)
    with pytest.raises(ValueError, match="below one population"):
        cs.optimize(task, "gc-pfo", budget=100)
    with pytest.raises(ValueError, match="valid algorithms: gc-pfo, pfo"):
        cs.optimize(task, "nelder-mead", budget=500)
    with pytest.raises(ValueError, match="multiple of particles"):
        cs.optimize(task, "gc-pfo", budget=500, population=120)
    with pytest.raises(ValueError, match="valid: .*sigma"):
        cs.optimize(task, "pfo", budget=500, sigmaa=0.1)
    with pytest.raises(ValueError, match="cov_from must be one of"):
        cs.optimize(task, "gc-pfo", budget=500, cov_from="both")


def test_cli_errors_name_valid_choices(tmp_path, capsys):
    from codescape.cli import main

    assert main(["optimize", "--algo", "bfgs", "--out", str(tmp_path / "a")]) == 2
    assert "valid algorithms: gc-pfo" in capsys.readouterr().err
    assert main(["optimize", "--set", "stepz=3", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "stepz" in err and "sigma" in err and "steps" in err


def test_cli_optimize_writes_outputs(tmp_path, capsys):
    from codescape.cli import main

    out = tmp_path / "run"
    args = ["optimize", "--task", "locomotion_84", "--algo", "pfo", "--budget", "300", "--population", "100",
            "--set", "steps=40", "--set", "sigma=0.3", "--out", str(out), "--quiet", "--no-render"]
    assert main(args) == 0
    cfg = cs.io.load_json(out / "config.json")
    assert cfg["seed"] == 0 and cfg["hyperparameters"]["sigma"] == 0.3 and cfg["task_config"]["steps"] == 40
    assert "jax" in cfg["versions"] and "evosax" in cfg["versions"]
    feats = cfg["versions"]["cpu_features"]  # XLA compiles for the CPU: the record says which
    assert feats == "unknown" or set(feats.split()) <= set(cs.io.SIMD_FLAGS)
    assert len(cs.io.read_table(out / "history.csv")) == 3
    printed = capsys.readouterr().out
    assert "of 6 region-iterations frozen" in printed and "moves refused (not finite)" in printed
    assert main(args) == 2  # refuses to overwrite without --resume
    assert main(args + ["--resume"]) == 0
