"""The README's and the guides' Python blocks run as written, and what they say holds: a custom
task's coordinates, its default population, the plug-in example from any directory, a progress
bar whose rate leaves the compile out."""

import re
from pathlib import Path

import numpy as np
import pytest

import codescape as cs

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(doc: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / doc).read_text(), flags=re.S)


def run_blocks(doc: str, where: Path, monkeypatch) -> dict:
    """Every Python block of ``doc``, in order, in one namespace, run from ``where`` (not the clone)."""
    monkeypatch.chdir(where)
    ns: dict = {}
    blocks = python_blocks(doc)
    assert blocks, f"{doc} has no Python block"
    for i, code in enumerate(blocks):
        exec(compile(code, f"{doc}, Python block {i + 1}", "exec"), ns)
    return ns


def test_the_readme_runs_as_written_and_its_custom_task_reaches_the_optimum(tmp_path, monkeypatch):
    ns = run_blocks("README.md", tmp_path, monkeypatch)
    assert ns["res"].algorithm.population == 10  # CMA-ES's 4 + floor(3 ln 10), not a paper task's 500
    assert ns["res"].best_loss < 1e-8
    np.testing.assert_allclose(np.asarray(ns["space"].to_physical(ns["res"].best_x)), 1.0, atol=1e-4)


def test_the_plugin_guide_runs_as_written_from_any_directory(tmp_path, monkeypatch):
    ns = run_blocks("docs/your-algorithm.md", tmp_path, monkeypatch)  # examples.random_search outside the clone
    assert ns["X"].shape == (8, 12) and np.isfinite(ns["res"].best_loss)


def test_a_plugin_file_is_named_by_its_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cls = cs.optim.resolve(f"{ROOT / 'examples' / 'random_search.py'}:RandomSearch")
    assert cls.name == "random-search" and cs.optim.resolve("examples.random_search:RandomSearch").name == cls.name
    with pytest.raises(ValueError, match="does not import.*no file"):
        cs.optim.resolve(f"{tmp_path / 'none.py'}:RandomSearch")


def _bowl(dim):
    import jax.numpy as jnp

    space = cs.tasks.DesignSpace(-3 * np.ones(dim), np.ones(dim), np.arange(dim) < dim // 2)
    return space, lambda p: jnp.sum((p + 1.0) ** 2)  # minimum at p = -1, the box's centre


def test_a_custom_task_receives_the_box_or_its_units_as_asked():
    space, loss = _bowl(4)
    box, physical = cs.tasks.custom(loss, space), cs.tasks.custom(loss, space, units="physical")
    x = np.array([-1.0, 0.0, 0.5, 1.0])
    assert float(box.loss(x)) == pytest.approx(float(np.sum((x + 1) ** 2)))
    assert float(physical.loss(x)) == pytest.approx(float(np.sum((np.asarray(space.to_physical(x)) + 1) ** 2)))
    assert float(physical.loss(np.zeros(4))) == 0.0  # the physical optimum -1 is the box's centre
    with pytest.raises(ValueError, match="units must be one of box, physical"):
        cs.tasks.custom(loss, space, units="metres")


@pytest.mark.parametrize("algo", cs.optim.names())
def test_a_custom_task_takes_each_algorithms_own_population_and_the_paper_tasks_keep_theirs(algo):
    space, loss = _bowl(84)
    custom = cs.tasks.custom(loss, space)
    a = cs.optim.make(algo)
    pop = cs.optim.default_population(custom, a)
    assert pop == a.population_for(84) and cs.optim.default_population(custom, algo) == pop
    assert cs.optim.make(algo, population=pop).population == pop  # a population the algorithm accepts
    if algo.startswith(("gc-pfo", "pfo")):
        assert pop == 5 * a.particles
    else:
        assert pop >= 4 + int(3 * np.log(84)) and pop <= 4 + int(3 * np.log(84)) + 2
    for name, want in (("locomotion_84", 250), ("locomotion_155", 500), ("manipulation_216", 500)):
        assert cs.optim.default_population(cs.tasks.make(name), algo) == want


def test_the_progress_bar_is_on_by_default_and_its_rate_leaves_the_first_step_out(capsys):
    from codescape.optim.result import Progress

    bar = Progress(1000, enabled=True)
    assert bar.rate(100, now=bar.t0 + 30.0) is None  # the first step: compile included, no rate yet
    assert bar.rate(300, now=bar.t0 + 31.0) == pytest.approx(200.0)  # 200 evaluations in the second after it
    space, loss = _bowl(3)
    cs.optimize(cs.tasks.custom(loss, space), "cma-es", budget=70, seed=0, confirm=False)
    err = capsys.readouterr().err
    assert "first step" in err and "70/70 evals" in err
    cs.optimize(cs.tasks.custom(loss, space), "cma-es", budget=70, seed=0, confirm=False, progress=False)
    assert capsys.readouterr().err == ""
