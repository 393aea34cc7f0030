"""Bad input on the command line is refused with exit 2 and a message that names the
cause (not a library's), and nothing is lost."""

import numpy as np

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
