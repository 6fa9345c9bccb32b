"""Runs a user can trust (issue 29): one writer per output directory, atomic outputs,
cost refused before work, seeds, exit statuses, counts checked against a stored batch,
and a property-based fuzz of ``--set``.

* The lock with real processes: a command in a subprocess holds ``--out``; a second
  command (this process) is refused naming its process id; Ctrl-C in the first one's
  compile window ends it with 130 and releases the lock; a SIGKILLed holder leaves a
  stale lock that is reported, and ``--force`` clears.
* Atomicity by killing a writer in the middle of an ``.npz``: the previous file is
  intact (SIGTERM and SIGKILL), and a handled interruption leaves no temporary file.
* Memory, disk and time refused with one line naming the key, before any compilation
  (``$AUVJAX_MEMORY_LIMIT``, ``$AUVJAX_TIME_LIMIT`` make the limits tiny).
* The fuzz: a random value of each key's type (and of the wrong types) for a random
  key, on a 1-s ``simulate``: exit 0, 1 or 2, one ``auvjax: error:`` line when it is not
  0, never a traceback, never longer than a bound.

Batches use the shape of tests/test_mc_resume.py (chunk 4, 50 s at dt = 0.05, float32);
simulate runs that of tests/test_cli_errors.py (1-s horizon): compiles are shared.
"""

import errno
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

import matplotlib.figure
import numpy as np
import pytest
from _pkg import subprocess_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import auvjax as aj
from auvjax.cli import main
from _cli import run_cli
from auvjax.outputs import save_figure, save_npz

LOCK = ".auvjax.lock"  # the lock's documented name (auvjax --help, docs/guide.md)
MAX_SEED = 2**63 - 1
BATCH = ["montecarlo", "--chunk", "4", "--set", "sim.horizon=50.0", "--set", "sim.dt=0.05",
         "--no-figures", "--no-progress", "--cpu-devices", "1"]
SIM = ["simulate", "--set", "sim.horizon=1.0", "--no-figures"]
TUNE = ["tune", "--steps", "1000", "--no-progress", "--no-figures", "--cpu-devices", "1",
        "--set", "tuning.horizon=10.0", "--set", "tuning.dt=0.05", "--set", "tuning.batch=4",
        "--set", "tuning.heldout=4"]


def _refused(argv, *needles, compiles=None):
    rc, _, err = run_cli(argv)
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("auvjax: error: "), err
    for s in needles:
        assert s in lines[0], lines[0]
    assert compiles is None or not compiles, compiles  # refused before any work
    return lines[0]


def _start(argv):
    env = subprocess_env(AUVJAX_CPU_DEVICES="1")
    return subprocess.Popen([sys.executable, "-m", "auvjax", *argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(path, p, limit=120.0):
    t0 = time.monotonic()
    while not path.exists():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < limit, f"{path} never appeared"
        time.sleep(0.02)


# --------------------------------------------------------------------------- the lock
def test_one_writer_per_out_and_ctrl_c_in_the_compile(tmp_path, compiles):
    out = tmp_path / "t"
    p = _start(TUNE + ["--out", str(out)])
    try:
        _wait_for(out / LOCK, p)
        line = _refused(SIM + ["--out", str(out)], "--out", f"in use by process {p.pid}",
                        "auvjax tune", compiles=compiles)
        assert "--force" in line
        time.sleep(1.0)  # in the tune's compile window
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("auvjax: ")
    assert not (out / LOCK).exists()  # released however the command ended


def test_stale_lock_is_reported_and_force_clears_it(tmp_path, compiles):
    out = tmp_path / "mc"
    p = _start(BATCH + ["--n", "40000", "--out", str(out)])
    try:
        _wait_for(out / LOCK, p)
    finally:
        p.kill()
        p.wait()
    assert (out / LOCK).exists()  # SIGKILL: nothing could remove it
    _refused(BATCH + ["--n", "4", "--out", str(out)], "stale lock", f"process {p.pid}",
             "no longer running", "--force", compiles=compiles)
    rc, _, err = run_cli(BATCH + ["--n", "4", "--force", "--out", str(out)])
    assert rc == 0, err
    assert not (out / LOCK).exists()
    with np.load(out / "runs.npz") as z:
        assert len(z["status"]) == 4


# ------------------------------------------------------------------------ atomic outputs
_WRITER = """
import signal, sys, time
import numpy as np
from auvjax.outputs import save_npz
target, how = sys.argv[1], sys.argv[2]
save_npz(target, {"old": np.arange(3.0)})
if how == "term":  # what the CLI does with SIGTERM (auvjax --help): an interrupt
    def stop(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)
class Slow(dict):
    def items(self):
        yield "new", np.ones(10**6)
        print("writing", flush=True)
        time.sleep(120)
        yield "late", np.zeros(1)
save_npz(target, Slow())
"""


@pytest.mark.parametrize("how", ["term", "kill"])
def test_a_writer_killed_mid_file_leaves_the_previous_file(tmp_path, how):
    target = tmp_path / "runs.npz"
    p = subprocess.Popen([sys.executable, "-c", _WRITER, str(target), how],
                         env=subprocess_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "writing"
        temps = [f for f in os.listdir(tmp_path) if f != "runs.npz"]
        assert len(temps) == 1 and os.path.getsize(tmp_path / temps[0]) > 8e6  # mid-write
        p.send_signal(signal.SIGTERM if how == "term" else signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        p.kill()
    with np.load(target) as z:
        assert z.files == ["old"] and np.array_equal(z["old"], np.arange(3.0))
    if how == "term":  # handled: the temporary file is gone too
        assert os.listdir(tmp_path) == ["runs.npz"]


def test_a_failing_figure_leaves_no_file(tmp_path):
    fig = matplotlib.figure.Figure()

    def broken(fname, **kw):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise OSError(errno.ENOSPC, "No space left on device")

    fig.savefig = broken
    with pytest.raises(OSError):
        save_figure(fig, tmp_path / "fig.png")
    assert os.listdir(tmp_path) == []


def test_npz_bytes_are_a_function_of_the_arrays(tmp_path):
    arrays = {"t": np.linspace(0, 1, 5), "status": np.arange(5, dtype=np.int32)}
    save_npz(tmp_path / "a.npz", arrays)
    time.sleep(1.1)  # a zip entry's timestamp has a 2-s resolution: cross a boundary
    save_npz(tmp_path / "b.npz", arrays)
    save_npz(tmp_path / "c.npz", {**arrays, "t": arrays["t"] + 1e-16 + 1e-12})
    a, b, c = ((tmp_path / f).read_bytes() for f in ("a.npz", "b.npz", "c.npz"))
    assert a == b and a != c


# ------------------------------------------------------------ environment failures: exit 3
@pytest.mark.parametrize("exc, needle", [
    (OSError(errno.ENOSPC, "No space left on device", "summary.json"), "No space left"),
    (MemoryError(), "out of memory"),
])
def test_environment_failure_is_one_line_and_exit_3(exc, needle, tmp_path, monkeypatch):
    real = os.replace

    def failing(src, dst, *a, **k):
        if str(dst).endswith((".npz", ".json")):
            raise exc
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", failing)
    rc, _, err = run_cli(SIM + ["--out", str(tmp_path / "o")])
    lines = err.strip().splitlines()
    assert rc == 3, err
    assert "Traceback" not in err and len(lines) == 1 and needle in lines[0], err
    # nothing half-written: neither the outputs nor their temporary files
    o = tmp_path / "o"
    left = os.listdir(o) if o.exists() else []
    assert not [f for f in left if f.endswith((".npz", ".json")) or "auvjax-tmp" in f], left


def test_an_output_name_taken_by_a_directory_is_refused(tmp_path, compiles):
    (tmp_path / "o" / "summary.json").mkdir(parents=True)
    _refused(SIM + ["--out", str(tmp_path / "o")], "summary.json", "is a directory",
             compiles=compiles)


# ------------------------------------------------------------------ cost, before any work
def test_memory_over_the_limit_is_refused_naming_save_every(tmp_path, monkeypatch, compiles):
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "4K")
    line = _refused(SIM + ["--out", str(tmp_path / "o")], "sim.save_every", "4 KiB",
                    "needs", compiles=compiles)
    assert "save_every = \"none\"" in line  # a way out
    assert not (tmp_path / "o").exists()  # a refused command leaves no trace
    _refused(BATCH + ["--n", "1000000", "--out", str(tmp_path / "b")], "montecarlo.n",
             "--n", compiles=compiles)
    _refused(["animate", "--set", "sim.horizon=5.0", "--out", str(tmp_path / "a.gif")],
             "sim.save_every", "animate needs", compiles=compiles)
    _refused(["manoeuvre", "--duration", "1e7", "--out", str(tmp_path / "m.csv")],
             "--duration 10000000.0", "--dt", compiles=compiles)
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "20G")  # 1e7 rows fit; 1e10 steps take days
    _refused(["manoeuvre", "--duration", "1e7", "--dt", "1.0", "--n-sub", "1000", "--out",
              str(tmp_path / "m.csv")], "--n-sub 1000", "days", "--yes", compiles=compiles)


def test_outputs_larger_than_the_free_disk_are_refused(tmp_path, monkeypatch, compiles):
    monkeypatch.setattr("shutil.disk_usage", lambda p: type("U", (), {"free": 1000})())
    _refused(SIM + ["--out", str(tmp_path / "o")], "sim.save_every", "free",
             compiles=compiles)


def test_absurd_time_needs_yes(tmp_path, compiles):
    line = _refused(BATCH + ["--n", "10", "--set", "sim.horizon=1e9", "--out",
                             str(tmp_path / "b")], "montecarlo.n = 10", "days", "--yes",
                    compiles=compiles)
    assert "sim.horizon = 1000000000.0" in line


def test_check_cost_thresholds(monkeypatch, tmp_path):
    cost = aj.jobs.Cost(memory=600e6, disk=0.0, seconds=100.0, key="k = 1", what="w",
                        remedy="less", time_key="t = 1")
    said = []
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "1G")
    monkeypatch.setenv("AUVJAX_TIME_LIMIT", "1000")
    with pytest.raises(aj.ConfigError, match="k = 1.*more than half.*--yes"):
        aj.jobs.check_cost(cost)  # 600 MB of 1 GiB: crowded
    aj.jobs.check_cost(cost, yes=True, echo=said.append)  # allowed, and announced
    assert len(said) == 1 and "estimate" in said[0] and "memory" in said[0]
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "500M")
    with pytest.raises(aj.ConfigError, match="k = 1.*more than the 500 MiB.*less"):
        aj.jobs.check_cost(cost, yes=True)  # over the limit: no --yes helps
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "10G")
    monkeypatch.setenv("AUVJAX_TIME_LIMIT", "50")
    with pytest.raises(aj.ConfigError, match="t = 1.*--yes"):
        aj.jobs.check_cost(cost)
    aj.jobs.check_cost(cost, yes=True, echo=said.append)
    for bad in ("-1", "x", "nan"):
        monkeypatch.setenv("AUVJAX_TIME_LIMIT", bad)
        with pytest.raises(aj.ConfigError, match="AUVJAX_TIME_LIMIT"):
            aj.jobs.check_cost(cost)
    monkeypatch.setenv("AUVJAX_MEMORY_LIMIT", "lots")
    with pytest.raises(aj.ConfigError, match="AUVJAX_MEMORY_LIMIT"):
        aj.jobs.check_cost(cost)


def test_simulate_cost_scales_with_the_samples():
    cfg = aj.load_config(overrides=["sim.horizon=100.0"])
    cost = lambda **kw: aj.jobs.simulate_cost(  # noqa: E731
        cfg.scenario, aj.SimOptions(horizon=100.0, **kw), None, cfg.controller, cfg.params)
    a, b = cost(save_every=1), cost(save_every=10)
    assert a.memory / b.memory == pytest.approx(10001 / 1001, rel=1e-12)
    assert a.seconds == b.seconds > 0 and cost(save_every=None).memory == 0


# -------------------------------------------------------------------------------- seeds
@pytest.fixture(scope="module")
def largest_seed(tmp_path_factory):
    d = tmp_path_factory.mktemp("seed")
    rc, _, err = run_cli(BATCH + ["--n", "4", "--seed", str(MAX_SEED), "--out", str(d)])
    assert rc == 0, err
    return d


def test_seeds_up_to_2_63_minus_1(largest_seed, tmp_path, compiles):
    with np.load(largest_seed / "runs.npz") as z:
        assert np.all(np.isfinite(z["metric_ise_y_e"])) and len(z["status"]) == 4
    assert f"seed = {MAX_SEED}" in (largest_seed / "config.toml").read_text()
    for seed in (MAX_SEED + 1, 99999999999999999999, -1):
        _refused(BATCH + ["--n", "4", "--seed", str(seed), "--out", str(tmp_path / "o")],
                 "montecarlo.seed", "2^63 - 1", compiles=compiles)
    _refused(TUNE + ["--seed", str(MAX_SEED + 1), "--out", str(tmp_path / "t")],
             "tuning.seed", compiles=compiles)
    _refused(SIM + ["--set", "montecarlo.seed=-3", "--out", str(tmp_path / "s")],
             "montecarlo.seed", compiles=compiles)


def test_the_device_count_is_folded_into_the_saved_config(largest_seed, tmp_path):
    """A batch's last bits depend on the devices it was split over, so config.toml
    records them (sim.cpu_devices) and a fresh process rerunning it (whose default would
    be one device per core) splits the same way: the same runs.npz, byte for byte."""
    text = (largest_seed / "config.toml").read_text()
    assert "cpu_devices = 1" in text
    env = {k: v for k, v in subprocess_env().items() if k != "AUVJAX_CPU_DEVICES"}
    out = tmp_path / "again"
    p = subprocess.run([sys.executable, "-m", "auvjax", "montecarlo", "--config",
                        str(largest_seed / "config.toml"), "--no-figures", "--no-progress",
                        "--out", str(out)], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "summary.json").read_text())["devices"] == 1
    assert (out / "runs.npz").read_bytes() == (largest_seed / "runs.npz").read_bytes()
    _refused(SIM + ["--set", "sim.cpu_devices=-2", "--out", str(tmp_path / "s")],
             "sim.cpu_devices")


def test_animate_counts_checked_against_the_batch(largest_seed, tmp_path, compiles):
    gif = str(tmp_path / "a.gif")
    _refused(["animate", "--from", str(largest_seed), "--runs", "5", "--out", gif],
             "--runs 5", "holds 4 runs", compiles=compiles)
    _refused(["animate", "--from", str(largest_seed), "--runs", "0", "--out", gif],
             "--runs", compiles=compiles)
    _refused(["animate", "--from", str(largest_seed), "--scenario", "circle", "--out", gif],
             "--scenario", "--from", compiles=compiles)


# --------------------------------------------------------------------------------- fuzz
def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                            "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return str(v)


_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-10.0, 10.0), st.sampled_from([0.0, -0.0, 1e-300, 1e300]))
_WRONG = st.one_of(st.booleans(), st.text(max_size=8), st.integers(-2**70, 2**70),
                   st.lists(st.floats(-5, 5), max_size=3))


def _values(kind: str):
    """Values of the schema's ``kind`` (and, a third of the time, of the wrong type)."""
    if kind.startswith("choice:"):
        right = st.sampled_from(kind[len("choice:"):].split("|"))
    else:
        right = {
            "float": _FLOATS, "int": st.integers(-2**65, 2**65), "bool": st.booleans(),
            "str": st.text(max_size=12), "int?": st.one_of(st.integers(-5, 10**9),
                                                           st.just("none")),
            "floats": st.lists(_FLOATS, max_size=4), "floats0": st.lists(_FLOATS, max_size=4),
            "points": st.lists(st.lists(_FLOATS, min_size=1, max_size=3), max_size=4),
        }.get(kind, st.text(max_size=8))
    return st.one_of(right, right, _WRONG)


_KEYS = sorted((s, k, kind) for s, keys in aj.SCHEMA.items() for k, (_, kind, _) in keys.items())


@st.composite
def _settings(draw):
    section, key, kind = draw(st.sampled_from(_KEYS))
    return f"{section}.{key}={_toml(draw(_values(kind)))}"


class _Hang(Exception):
    pass


def _alarm(*_):
    raise _Hang


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(setting=_settings())
def test_fuzz_set_never_crashes(setting):
    """``simulate --set sim.horizon=1.0 --set KEY=VALUE``: exit 0, 1 or 2, never a
    traceback, and never more than 60 s (``$AUVJAX_TIME_LIMIT`` = 2 s: a value that asks
    for longer is refused before it starts)."""
    old = signal.signal(signal.SIGALRM, _alarm)
    os.environ["AUVJAX_TIME_LIMIT"] = "2"
    signal.alarm(60)
    try:
        with tempfile.TemporaryDirectory() as d:
            rc, _, err = run_cli(SIM + ["--set", setting, "--out", os.path.join(d, "o")])
    except _Hang:
        pytest.fail(f"--set {setting}: still running after 60 s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        del os.environ["AUVJAX_TIME_LIMIT"]
    assert rc in (0, 1, 2), (setting, rc, err)
    assert "Traceback" not in err, (setting, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("auvjax: error: "), (setting, err)


# --------------------------------------------------------------------------------- help
def _help(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_help_is_plain_text_and_lists_the_exit_statuses(capsys):
    mc = _help(["montecarlo", "--help"], capsys)
    assert "runs.npz" in mc and "``" not in mc and ":func:" not in mc and ":mod:" not in mc
    top = " ".join(_help(["--help"], capsys).split())
    for status in ("0 done", "1 a simulate run diverged or an identify fit did not converge",
                   "2 bad input", "3 an internal",
                   "130 Ctrl-C", "143 SIGTERM"):
        assert status in top, status
    for name in ("AUVJAX_MEMORY_LIMIT", "AUVJAX_TIME_LIMIT", "--yes", "--force", LOCK):
        assert name in top, name
