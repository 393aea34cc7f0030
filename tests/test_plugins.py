"""Algorithms from outside the package: a ``module.path:ClassName`` anywhere a name is
taken, names an installed package registers through entry points, clear errors for bad ones,
and an algorithm joining a committed study with only its own cells run."""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import codescape as cs
from codescape import optim
from codescape.study import plan as pl
from codescape.study import load_results, reproduce, scale, summarise
from codescape.study.summary import References
from codescape.study.documents import render
from codescape.study.documents.doc import markdown

ROOT = Path(__file__).parent.parent
EXAMPLE = "examples.random_search:RandomSearch"
FIXTURE = Path(__file__).parent / "data" / "smoke-store"


@pytest.fixture
def bowl():
    space = cs.tasks.DesignSpace(-jnp.ones(6), jnp.ones(6), jnp.arange(6) < 3, [f"p{i}" for i in range(6)])
    return cs.tasks.custom(lambda x: jnp.sum((x - 0.3) ** 2), space, name="bowl")


@pytest.fixture(autouse=True)
def _examples_importable(monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples are imported from the directory the command runs in


def test_a_path_names_an_algorithm_anywhere_a_name_is_taken(bowl):
    a = optim.make(EXAMPLE, radius=0.2)
    assert type(a).__name__ == "RandomSearch" and a.radius == 0.2 and not a.uses_grad
    assert "radius" in optim.hyperparameters(EXAMPLE)
    res = cs.optimize(bowl, EXAMPLE, budget=800, population=16, seed=0, radius=0.2)
    assert res.best_loss < 0.05  # it searches: the bowl's minimum is 0
    again = cs.optimize(bowl, EXAMPLE, budget=800, population=16, seed=0, radius=0.2)
    assert again.best_loss == res.best_loss  # same seed, same result
    many = cs.optimize_many(bowl, EXAMPLE, seeds=[0, 1], hparams={"radius": [0.1, 0.2]}, budget=320, population=16)
    assert len(many) == 4 and all(np.isfinite(r.best_loss) for r in many)


@dataclasses.dataclass(frozen=True)
class _AsDocumented(optim.Algorithm):
    """A plug-in written to the documented interface, ``init(self, key, dim)``: no ``morphology``."""

    def init(self, key, dim):
        return jnp.zeros(dim)

    def ask(self, key, state):
        X = jnp.clip(state + 0.3 * jax.random.normal(key, (self.require("population"), state.shape[0])), -1, 1)
        return X, state

    def tell(self, state, X, losses, grads):
        return X[jnp.argmin(losses)]


def test_a_plugin_written_as_documented_runs(bowl):
    res = cs.optimize(bowl, _AsDocumented(), budget=320, population=16, seed=0)
    assert np.isfinite(res.best_loss) and res.best_loss < float(bowl.batch_loss(jnp.zeros((1, 6)))[0])


@dataclasses.dataclass(frozen=True)
class _NoTell(optim.Algorithm):

    def init(self, key, dim, morphology=None):
        return {}

    def ask(self, key, state):
        return jnp.zeros((1, 1)), state


def test_a_bad_path_is_a_clear_error_naming_what_is_wrong(tmp_path, capsys):
    cases = {"examples.nothing_here:X": "does not import",
             "examples.random_search:Nope": "has no 'Nope'; its classes: .*RandomSearch",
             "json:loads": "is a function, not a class",
             "examples.random_search:State": "State is not a codescape.optim.Algorithm",
             f"{__name__}:_NoTell": "does not implement tell",
             "no-such-algorithm": "unknown algorithm 'no-such-algorithm'; valid algorithms: gc-pfo, .* 'module.path:ClassName'",
             "examples.random_search": "unknown algorithm"}
    for spec, message in cases.items():
        with pytest.raises(ValueError, match=message):
            optim.make(spec)
    from codescape.cli import main

    assert main(["optimize", "--algo", "examples.nothing_here:X", "--out", str(tmp_path / "x")]) != 0
    assert "module 'examples.nothing_here' does not import" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_an_installed_package_registers_its_names_through_entry_points(tmp_path, monkeypatch, bowl):
    """A distribution on the path with an entry point of group ``codescape.algorithms`` (what
    ``pip install`` of a plug-in leaves in site-packages) makes its name appear."""
    (tmp_path / "myplugin").mkdir()
    (tmp_path / "myplugin" / "__init__.py").write_text(textwrap.dedent("""
        from dataclasses import dataclass
        from typing import ClassVar
        from examples.random_search import RandomSearch

        @dataclass(frozen=True)
        class WideSearch(RandomSearch):
            name: ClassVar[str] = "wide-search"
            radius: float = 0.5
        """))
    dist = tmp_path / "myplugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myplugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[codescape.algorithms]\nwide-search = myplugin:WideSearch\n"
                                           "broken = myplugin:Missing\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert {"wide-search", "broken"} <= set(optim.names())
    assert optim.make("wide-search").radius == 0.5
    assert np.isfinite(cs.optimize(bowl, "wide-search", budget=160, population=16).best_loss)
    with pytest.raises(ValueError, match="entry point 'myplugin:Missing' of group codescape.algorithms"):
        optim.make("broken")
    from codescape.cli import main

    assert main(["optimize", "--task", "locomotion_84", "--set", "steps=50", "--algo", "wide-search",
                 "--budget", "32", "--population", "16", "--out", str(tmp_path / "run"), "--no-render",
                 "--quiet"]) == 0
    sys.modules.pop("myplugin", None)


def test_the_study_declarations_are_the_algorithms_own():
    sc = scale("paper")
    assert optim.resolve("cma-es").study_grid(sc, "locomotion_84") == [
        ({"sigma": s}, p) for s in (0.1, 0.2, 0.4, 0.8) for p in (50, 250)]
    assert [hp for hp, _ in optim.resolve("adam").study_grid(sc, "locomotion_84")] == [
        {"learning_rate": lr} for lr in sc.learning_rates]
    assert optim.resolve("gc-pfo").study_grid(sc, "locomotion_155") == [({"particles": 50, "sigma": 0.2}, None)]
    assert optim.resolve(EXAMPLE).study_grid(sc, "locomotion_84") == [({"radius": 0.1}, None), ({"radius": 0.3}, None)]
    assert optim.resolve(EXAMPLE).tuned == "radius" and optim.resolve("gc-pfo").tuned is None

    @dataclasses.dataclass(frozen=True)
    class Plain(optim.resolve(EXAMPLE)):
        tuning = {}

    assert Plain.study_grid(sc, "locomotion_84") == [({}, None)]  # nothing declared: its own defaults


def test_each_algorithm_declares_its_role_label_colour_and_rank_and_the_study_asks_the_registry():
    from codescape.optim.base import ROLES
    from codescape.study import names, plan, store

    cls = [optim.resolve(n) for n in optim.names()]
    assert all(c.role in ROLES and c.label and c.colour for c in cls)
    assert [c.rank for c in cls] == sorted({c.rank for c in cls})  # distinct, in the listing's order
    assert plan.BASELINES == ("sgd", "adam", "cma-es", "ga") and plan.VARIANTS == ("gc-pfo+",)
    assert plan.ALGORITHMS == ("gc-pfo", "pfo", "gc-pfo+", "sgd", "adam", "cma-es", "ga")
    assert plan.ABLATIONS == ("gc-pfo", "pfo", "gc-pfo-no-p2", "gc-pfo-no-p3")
    assert optim.names("variant") == ["gc-pfo+", "gc-pfo++"] and optim.names("peer") == ["guided-es", "sep-cma-es", "asebo"]
    assert names.label("cma-es@paper-locomotion") == "CMA-ES (paper-locomotion selection)"
    assert names.label(EXAMPLE) == EXAMPLE and names.colour(EXAMPLE) is None  # nothing imported to name it

    @dataclasses.dataclass(frozen=True)
    class Mine(optim.GCPFO):  # a plug-in built on GC-PFO is not GC-PFO to the report
        pass

    assert (Mine.role, Mine.label, Mine.colour, Mine.in_study) == ("plug-in", None, None, False)
    assert store._gc_family("gc-pfo-no-p3") and store._gc_family("pfo") and not store._gc_family("cma-es")
    with pytest.raises(ValueError, match="valid roles: method, ablation"):
        optim.names("baselines")


def test_bad_algorithms_for_a_study_are_clear_errors_that_write_nothing(tmp_path):
    copy = tmp_path / "store"
    shutil.copytree(FIXTURE, copy)
    before = sorted(p.relative_to(copy) for p in copy.rglob("*"))
    for name, message in (("examples.nothing_here:X", "does not import"), ("cma-es", "one of the study's own"),
                          (f"{__name__}:Empty", "grid is empty on locomotion_84")):
        with pytest.raises(ValueError, match=message):
            reproduce("smoke", tmp_path / "out", results=copy, algorithms=[name], progress=False)
    assert not (tmp_path / "out").exists()
    assert sorted(p.relative_to(copy) for p in copy.rglob("*")) == before


@dataclasses.dataclass(frozen=True)
class Empty(_NoTell):
    """An algorithm whose study grid is empty."""

    def tell(self, state, X, losses, grads):
        return state

    @classmethod
    def study_grid(cls, scale, task):
        return []


@pytest.mark.xdist_group("smoke")
def test_the_example_joins_the_committed_smoke_store_and_only_its_cells_run(tmp_path):
    copy = tmp_path / "store"
    shutil.copytree(FIXTURE, copy)
    had = {str(p.parent.relative_to(copy / "cells")) for p in (copy / "cells").rglob("cell.json")}
    out = tmp_path / "study"
    parts = json.loads((copy / "study.json").read_text())["only"]["parts"]  # the parts the store has run
    r = reproduce("smoke", out, results=copy, only=parts, algorithms=[EXAMPLE], progress=False, report=False)
    assert not r["failed"]
    ran = {i for i in r["cells"] if i not in had}
    mine = EXAMPLE.replace(":", ".")

    def its_own(i):  # its benchmark, extension and efficiency runs, and the checks of its designs
        spec = r["cells"][i]["spec"]
        return spec["algo"] == EXAMPLE or mine in str(spec["extra"].get("design", ""))

    assert ran and all(its_own(i) for i in ran), sorted(i for i in ran if not its_own(i))
    sc = dataclasses.replace(scale("smoke"), algorithms=(EXAMPLE,))
    assert {c.id for t in sc.tasks for c in pl.benchmark_cells(sc, t) if c.algo == EXAMPLE} <= ran
    assert any("/timestep/" in i for i in ran) and any(r["cells"][i]["spec"]["restarts"] for i in ran)  # efficiency
    s = summarise(load_results(out), References())  # the report's numbers; its documents without the figures
    for t in sc.tasks:
        b = s["benchmark"][t]
        assert EXAMPLE in b["improvement"] and EXAMPLE in b["added_margin"] and EXAMPLE in b["ranking"]
    assert s["added_algorithms"] == [EXAMPLE]
    md = markdown(render(s))
    assert "Every algorithm in the study, ranked" in md and "added, not the paper's" in md
    assert (copy / "study.json").read_text().count("random_search") == 1  # the store keeps it in its study
    again = reproduce("smoke", tmp_path / "again", results=copy, only=parts, progress=False, report=False)  # no --algorithm
    assert sorted(again["cells"]) == sorted(r["cells"])  # the store holds its cells: nothing runs, nothing is lost
