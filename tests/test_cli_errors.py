"""Every user mistake on the command line: one line ``auvjax: error: ...`` naming the
path or field, exit status 2, no traceback, nothing compiled and nothing written; an
``OSError`` inside the project's own code keeps its traceback; SIGTERM is turned into
an interrupt; ``montecarlo --precision`` and ``sim.precision`` never silently disagree.

Everything here is refused before any tracing, except one float64 batch (2 runs, 1 s).
"""

import contextlib
import io
import json
import os
import signal

import pytest

import auvjax as aj
from auvjax.cli import main
from auvjax.jobs import (EXIT_INTERRUPTED, EXIT_TERMINATED, Interrupted, batch_precision,
                         sigterm_as_interrupt)
from auvjax.jobs import interrupt_message, interrupt_status

SHORT = ["--set", "sim.horizon=1.0"]
COMMANDS = {
    "simulate": ["simulate", *SHORT, "--no-figures"],
    "montecarlo": ["montecarlo", "--n", "2", *SHORT, "--no-figures", "--no-progress"],
    "tune": ["tune", "--steps", "1", "--batch", "2", "--no-figures", "--no-progress"],
    "compare": ["compare", *SHORT, "--no-figures"],
    "animate": ["animate", *SHORT],
}


#: Compiled while a configuration is validated, by design: ``load_config`` runs the
#: controller's check, whose RK4 stiffness check evaluates the initial y_e on the path.
def _refused(argv, *needles, compiles=None):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    lines = err.getvalue().strip().splitlines()
    assert rc == 2, err.getvalue()
    assert len(lines) == 1 and lines[0].startswith("auvjax: error: "), err.getvalue()
    for s in needles:
        assert s in lines[0], lines[0]
    if compiles is not None:
        assert not compiles  # refused before any work
    return lines[0]


@pytest.fixture
def files(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "latin.toml").write_bytes(b'[gains]\nk1 = "\xff\xfe"\n')
    (tmp_path / "bad.toml").write_text("[gains\n")
    (tmp_path / "adir.toml").mkdir()
    return tmp_path


def _out(cmd, path):
    return str(path) + ".gif" if cmd == "animate" else str(path)


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("case", ["out_under_file", "out_is_file", "out_in_proc",
                                  "config_missing", "config_dir", "config_not_utf8",
                                  "config_bad_toml", "config_under_file"])
def test_bad_paths_refused_in_one_line(cmd, case, files, compiles):
    d = files
    good_out = _out(cmd, d / "o")
    argv, needles = {
        "out_under_file": (["--out", _out(cmd, d / "afile" / "sub")],
                           [str(d / "afile"), "is a file, not a directory"]),
        "out_is_file": (["--out", str(d / "afile")] if cmd != "animate" else
                        ["--out", str(d / "afile.gif" / "x.gif")], [str(d / "afile")]),
        "out_in_proc": (["--out", _out(cmd, "/proc/auvjax-x")], ["/proc/auvjax-x"]),
        "config_missing": (["--config", str(d / "nope.toml"), "--out", good_out],
                           ["nope.toml", "No such file"]),
        "config_dir": (["--config", str(d / "adir.toml"), "--out", good_out],
                       ["adir.toml", "Is a directory"]),
        "config_not_utf8": (["--config", str(d / "latin.toml"), "--out", good_out],
                            ["latin.toml", "not UTF-8", "offset 14"]),
        "config_bad_toml": (["--config", str(d / "bad.toml"), "--out", good_out],
                            ["bad.toml", "not valid TOML"]),
        "config_under_file": (["--config", str(d / "afile" / "x.toml"), "--out", good_out],
                              ["afile", "Not a directory"]),
    }[case]
    if case == "out_is_file" and cmd == "animate":
        (d / "afile.gif").write_text("x")
    _refused(COMMANDS[cmd] + argv, *needles, compiles=compiles)
    if case.startswith("config"):  # nothing written (the directory may be created)
        assert not (d / "o").exists() or not os.listdir(d / "o")


@pytest.mark.parametrize("argv, needles", [
    (["--from", "{d}/nodir"], ["--from", "nodir", "no such directory"]),
    (["--from", "{d}/afile"], ["--from", "afile", "not a directory"]),
    (["--from", "{d}/adir.toml"], ["--from", "neither trajectory.npz"]),
    (["--out", "{d}/a.png"], ["--out", "a.png", ".gif"]),
    (["--out", "{d}/adir.toml"], ["--out", "adir.toml"]),
])
def test_animate_sources_refused(argv, needles, files, compiles):
    argv = [a.format(d=files) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(files / "a.gif")]
    _refused(["animate", *argv], *needles, compiles=compiles)


@pytest.mark.parametrize("name", ["runs.npz", "trajectory.npz"])
def test_animate_source_that_is_not_an_archive_is_named(name, files, compiles):
    src = files / "src"
    src.mkdir()
    (src / name).write_bytes(b"\x93NUMPY junk")
    (src / "config.toml").write_text("[sim]\n")
    _refused(["animate", "--from", str(src), "--out", str(files / "a.gif")],
             "--from", str(src / name), compiles=compiles)


def test_empty_out_refused(tmp_path, monkeypatch, compiles):
    monkeypatch.chdir(tmp_path)  # '' would have meant the working directory
    _refused(["simulate", *SHORT, "--out", ""], "--out is empty", compiles=compiles)
    assert not os.listdir(tmp_path)


def test_corrupt_chunk_manifest_is_named(tmp_path, compiles):
    (tmp_path / "chunks").mkdir()
    (tmp_path / "chunks" / "manifest.json").write_text("not json")
    _refused(COMMANDS["montecarlo"] + ["--resume", "--out", str(tmp_path)],
             "manifest.json", "delete", compiles=compiles)


def test_internal_oserror_keeps_its_traceback(monkeypatch, tmp_path, capsys):
    """A real OSError in the project's code is a bug: its traceback is printed, then one
    line, exit 3 (not 1, a diverged run, nor 2, bad input)."""
    import auvjax.jobs._simulate as js

    def broken(*a, **k):
        raise FileNotFoundError(2, "No such file or directory", "/internal/table.dat")

    monkeypatch.setattr(js, "plant_from_config", broken)
    assert main(["simulate", *SHORT, "--no-figures", "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and "FileNotFoundError" in err
    assert err.strip().splitlines()[-1].startswith("auvjax: error: internal error")


def test_sigterm_becomes_an_interrupt():
    with pytest.raises(KeyboardInterrupt) as info:
        with sigterm_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10**6):  # the handler runs at the next bytecode boundary
                pass
    exc = info.value
    assert isinstance(exc, Interrupted) and exc.signum == signal.SIGTERM
    assert interrupt_status(exc) == EXIT_TERMINATED == 143
    assert interrupt_message(exc) == "auvjax: terminated (SIGTERM)"
    assert interrupt_status(KeyboardInterrupt()) == EXIT_INTERRUPTED == 130
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # restored


# --------------------------------------------------------------- --precision vs sim.precision
def test_precision_rule():
    plain = aj.load_config()
    f64 = aj.load_config(overrides=["sim.precision=float64"])
    f32 = aj.load_config(overrides=["sim.precision=float32"])
    assert batch_precision(plain) == "float32"  # the batch's own default
    assert batch_precision(plain, "float64") == "float64"
    assert batch_precision(f64) == "float64"  # the config's choice is not overridden
    assert batch_precision(f64, "float64") == "float64"
    assert batch_precision(f32, "float32") == "float32"
    with pytest.raises(aj.ConfigError, match="--precision float32 conflicts with "
                       "sim.precision = 'float64'"):
        batch_precision(f64, "float32")


def test_precision_conflict_refused_on_the_cli(tmp_path, compiles):
    _refused(COMMANDS["montecarlo"] + ["--precision", "float32", "--set",
                                       "sim.precision=float64", "--out", str(tmp_path)],
             "--precision float32", "sim.precision = 'float64'", compiles=compiles)
    assert not (tmp_path / "runs.npz").exists()


def test_config_precision_reaches_the_batch(tmp_path):
    rc = main(COMMANDS["montecarlo"] + ["--set", "sim.precision=float64", "--out",
                                        str(tmp_path)])
    assert rc == 0
    assert json.loads((tmp_path / "summary.json").read_text())["precision"] == "float64"


@pytest.mark.parametrize("argv, needle", [
    (["montecarlo", "--precision", "float16", "--out", "o"], "--precision: invalid choice"),
    (["montecarlo", "--n", "abc", "--out", "o"], "--n: invalid int value: 'abc'"),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (["nope"], "invalid choice: 'nope'"),
    ([], "required: COMMAND"),
])
def test_argparse_mistakes_are_one_line(argv, needle, capsys, compiles):
    """argparse's own refusals (bad choice, bad type, unknown option, no command) are
    one line naming the option and value, status 2, without the usage block."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvjax") and ": error: " in lines[0], lines
    assert needle in lines[0] and "--help" in lines[0], lines[0]
    assert not compiles


@pytest.mark.parametrize("argv, needles", [
    (["--set", "controller.bound=-0.5"], ["controller.bound", "-0.5"]),
    (["--set", "controller.loop_margin=0.7"], ["controller.loop_margin"]),
    (["--scenario", "current-steady", "--set", "controller.tau_v_max=50"],
     ["controller.tau_v_max = 50.0", "plant.tau_v_max = 100.0"]),
    (["--set", "controller.tau_u_max=1500"], ["controller.tau_u_max", "plant.tau_u_max = 0.0"]),
], ids=["negative_bound", "margin", "limits_disagree", "limit_without_plant_limit"])
def test_paper_current_robustness_input_refused(argv, needles, tmp_path, compiles):
    """Issue 25: a bad projection bound or loop margin, and thrust limits the controller
    and the plant disagree on, are refused in one line naming the key (exit 2)."""
    _refused(["simulate", *SHORT, "--no-figures", "--out", str(tmp_path / "o"),
              "--set", "controller.type=paper-current", *argv], *needles, compiles=compiles)
