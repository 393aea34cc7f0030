"""Bad input on the command line is refused with exit 2 and a message that names the
cause (not a library's), and nothing is lost."""

import numpy as np
import pytest

import codescape as cs
from codescape import tasks
from codescape.cli import main
from codescape.runs import record_differences


def _err(capsys, argv) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_bad_design_files_name_the_file_and_what_was_expected(tmp_path, capsys):
    garbage = tmp_path / "design.npz"
    garbage.write_bytes(b"PK\x03\x04 not a zip archive at all")
    pickled = tmp_path / "objects.npz"
    np.savez(pickled, x=np.array([object()], dtype=object))
    text = tmp_path / "design.txt"
    text.write_text("0.1 0.2 zero\n")
    for f, want in ((garbage, "an .npz archive with an array 'x'"), (pickled, "an .npz archive with an array 'x'"),
                    (text, "a text file of numbers")):
        err = _err(capsys, ["evaluate", "--task", "locomotion_84", "--design", str(f)])
        assert f"{f} is not a valid design file" in err and want in err, err
        assert "contains pickled" not in err and "could not convert" not in err


def test_a_corrupted_checkpoint_says_what_to_do(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["optimize", "--task", "locomotion_84", "--algo", "pfo", "--budget", "200", "--population", "100",
            "--set", "steps=40", "--out", str(out), "--quiet", "--no-render"]  # test_optim's programs
    assert main(args) == 0
    capsys.readouterr()
    before = (out / "history.csv").read_bytes()
    (out / "checkpoint.npz").write_bytes(b"\x00" * 64)
    err = _err(capsys, args + ["--resume"])
    assert "checkpoint.npz is not a valid checkpoint file" in err and "delete checkpoint.npz" in err, err
    assert (out / "history.csv").read_bytes() == before  # nothing else was touched


def test_plot_of_a_folder_that_is_no_analysis_says_so(tmp_path, capsys):
    err = _err(capsys, ["plot", str(tmp_path)])
    assert "is not an analysis directory" in err and "codescape analyze" in err and "Errno" not in err


def test_a_changed_setting_is_named_alone():
    task = tasks.make("locomotion_84", steps=40)
    a = cs.optimize(task, "pfo", budget=100, population=100, seed=0, sigma=0.2, confirm=False).config
    b = cs.optimize(task, "pfo", budget=100, population=100, seed=0, sigma=0.3, confirm=False).config
    assert record_differences(a, b) == ["hyperparameters.sigma: 0.2 -> 0.3"]


def _short(capsys, run) -> str:
    """What ``run`` raises (or, for a command line, prints with exit 2)."""
    if isinstance(run, list):
        return _err(capsys, run)
    with pytest.raises(ValueError) as e:
        run()
    return str(e.value)


def test_the_algorithm_is_checked_before_its_settings_and_both_before_the_budget(tmp_path, monkeypatch, capsys):
    (tmp_path / "mymod.py").write_text("X = 1\n")  # a module that imports, without the class asked for
    monkeypatch.syspath_prepend(str(tmp_path))
    task = tasks.make("locomotion_84", steps=40)
    short = 100  # below one population (250): the budget is wrong too, and named last
    wrong_name = "module 'mymod' has no 'NoSuchClass'"
    wrong_key, wrong_value = "unknown hyperparameter(s) ['sigmaa']", "sigma must be > 0"
    over = "is below one population"
    cases = [  # (how it is called, what it must say first)
        (lambda: cs.optimize(task, "mymod:NoSuchClass", budget=short), wrong_name),
        (lambda: cs.optimize(task, "no-such-algo", budget=short, sigmaa=1.0), "valid algorithms: "),
        (lambda: cs.optimize(task, "cma-es", budget=short, sigmaa=1.0), wrong_key),
        (lambda: cs.optimize(task, "cma-es", budget=short, sigma=-1.0), wrong_value),
        (lambda: cs.optimize(task, cs.optim.make("cma-es"), budget=short, sigma=0.1), "not both"),
        (lambda: cs.optimize(task, "cma-es", budget=short), over),
        (lambda: cs.optim.optimize_many(task, "mymod:NoSuchClass", seeds=(0,), budget=short), wrong_name),
        (lambda: cs.optim.optimize_many(task, "cma-es", hparams={"sigma": [0.1, -1.0]}, budget=short), wrong_value),
        (lambda: cs.optim.optimize_many(task, "cma-es", hparams={"bounds": ["clip"]}, budget=short), "numeric"),
        (lambda: cs.optim.optimize_many(task, "cma-es", hparams={"sigma": [0.1]}, budget=short), over),
        (["optimize", "--task", "locomotion_84", "--algo", "mymod:NoSuchClass", "--budget", str(short)], wrong_name),
        (["optimize", "--task", "locomotion_84", "--algo", "cma-es", "--set", "sigma=-1", "--budget", str(short),
          "--out", str(tmp_path / "run")], wrong_value),
        (["reproduce", "--scale", "smoke", "--algorithm", "mymod:NoSuchClass", "--out", str(tmp_path / "s")],
         wrong_name),
    ]
    for run, first in cases:
        said = _short(capsys, run)
        assert first in said, (first, said)
        if first != over:
            assert over not in said, said
    assert not (tmp_path / "run").exists() and not (tmp_path / "s" / "cells").exists()  # nothing was started


def test_a_study_grid_whose_settings_do_not_build_is_refused_before_any_cell(tmp_path, monkeypatch, capsys):
    (tmp_path / "badgrid.py").write_text(
        "from dataclasses import dataclass\n"
        "from typing import ClassVar\n"
        "from codescape import optim\n\n"
        "@dataclass(frozen=True)\n"
        "class BadGrid(optim.CMAES):\n"
        "    name: ClassVar[str] = 'bad-grid'\n\n"
        "    @classmethod\n"
        "    def study_grid(cls, scale, task):\n"
        "        return [({'sigma': -0.5}, None)]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    err = _err(capsys, ["reproduce", "--scale", "smoke", "--algorithm", "badgrid:BadGrid", "--out", str(tmp_path / "s"),
                        "--quiet"])
    assert "--algorithm badgrid:BadGrid: its study grid on locomotion_84 sets {'sigma': -0.5}" in err, err
    assert "sigma must be > 0" in err and not (tmp_path / "s" / "cells").exists()


def test_a_path_that_cannot_be_written_and_a_budget_below_one_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "afile").write_text("not a directory")
    base = ["optimize", "--task", "locomotion_84", "--algo", "pfo", "--population", "100", "--set", "steps=40",
            "--quiet", "--no-render"]
    err = _err(capsys, base + ["--budget", "200", "--out", str(tmp_path / "afile" / "run")])
    assert err.startswith("codescape: error: ") and "Not a directory" in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1
    err = _err(capsys, base + ["--budget", "-100", "--out", str(tmp_path / "neg")])
    assert "budget must be a positive number of loss evaluations, got -100" in err, err


def test_a_budget_that_is_not_a_multiple_of_the_population_says_what_it_spends(tmp_path, capsys):
    from codescape.cli import main

    args = ["optimize", "--task", "locomotion_84", "--algo", "pfo", "--budget", "250", "--population", "100",
            "--set", "steps=40", "--out", str(tmp_path / "run"), "--quiet", "--no-render"]  # test_optim's programs
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert "budget 250 is not a multiple of the population (100): the run spends 200 evaluations (2 iterations)" in err
    assert "after 200 evaluations" in out and "diagnostics.csv" in out  # PFO writes its regions' diagnostics
    err = _err(capsys, args)  # the same command again: one line that offers the ways on
    assert "holds a run already; pass --resume to continue it, --overwrite to start again in it" in err, err
    assert f"--out {tmp_path / 'run-2'}" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "run" / "stale.txt").write_text("from the run before")
    assert main(args + ["--overwrite"]) == 0 and not (tmp_path / "run" / "stale.txt").exists()
    assert "after 200 evaluations" in capsys.readouterr().out
    assert "pass one" in _err(capsys, args + ["--overwrite", "--resume"])
    args[4], args[-3] = "cma-es", str(tmp_path / "cma")
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "diagnostics.csv" not in out and not (tmp_path / "cma" / "diagnostics.csv").exists()  # no regions


def test_every_option_of_every_subcommand_says_what_it_does_and_its_default():
    import argparse

    from codescape.cli import SUBCOMMANDS, build_parser

    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for name in SUBCOMMANDS:
        p = subs[name]
        text = p.format_help()
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            assert a.help, f"codescape {name} {a.option_strings or a.dest} has no help text"
            if a.option_strings and a.default not in (None, False, [], argparse.SUPPRESS) and a.default is not False:
                flat = " ".join(text.split())
                assert f"default: {a.default}" in flat or "default" in a.help, (name, a.dest)
    flat = " ".join(subs["optimize"].format_help().split())
    assert "--seed SEED random seed: the same seed gives the same run (default: 0)" in flat
    assert "(default: 5)" in flat and "(default: 25000)" in flat
