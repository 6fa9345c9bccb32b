"""Multi-process runs through ``jax.distributed`` on one host (docs/cluster.md).

Two ``auvjax`` processes on 127.0.0.1, one CPU device each, talking through gloo
collectives, run the same command; their result must equal the one-process run on
the same device layout (one process, two CPU devices) bit for bit: each device runs
the same program on the same runs, only the devices' owners differ. Process 0 alone
writes the outputs. The option checks run in-process (no JAX backend needed).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _pkg import subprocess_env

from auvjax.cli import main

pytestmark = pytest.mark.slow

MC = ["montecarlo", "--n", "6", "--set", "sim.horizon=2", "--no-figures", "--no-progress"]
TUNE = ["tune", "--steps", "2", "--batch", "2", "--set", "tuning.heldout=2",
        "--set", "tuning.horizon=1", "--set", "sim.horizon=1", "--set", "sim.dt=0.02",
        "--tune", "k0,k1",
        "--no-figures", "--no-progress"]


def _env():
    env = subprocess_env(JAX_PLATFORMS="cpu")  # the auvjax under test (tests/_pkg.py)
    env.pop("XLA_FLAGS", None)
    env.pop("AUVJAX_DISTRIBUTED", None)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(argv, cwd, log):
    return subprocess.Popen([sys.executable, "-m", "auvjax"] + argv, cwd=cwd, env=_env(),
                            stdout=log, stderr=subprocess.STDOUT)


def _wait(procs, logs, timeout=900):
    try:
        for p in procs:
            p.wait(timeout=timeout)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, log in zip(procs, logs):
        assert p.returncode == 0, Path(log).read_text()[-3000:]


def _run_pair(argv, tmp, name):
    """Start the one-process run (2 CPU devices) and the two-process run (1 device
    each) of ``argv`` at once; return (single dir, multi dir) when all are done."""
    single, multi = tmp / f"{name}-1", tmp / f"{name}-2"
    port = _free_port()
    dist = ["--coordinator", f"127.0.0.1:{port}", "--num-processes", "2"]
    logs = [tmp / f"{name}-{k}.log" for k in ("single", "p0", "p1")]
    fh = [open(f, "w") for f in logs]
    try:
        procs = [_start(argv + ["--cpu-devices", "2", "--out", str(single)], tmp, fh[0])]
        procs += [_start(argv + ["--cpu-devices", "1", "--out", str(multi)] + dist
                         + ["--process-id", str(i)], tmp, fh[1 + i]) for i in (0, 1)]
        _wait(procs, logs)
    finally:
        for f in fh:
            f.close()
    return single, multi


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both pairs started together (they compile concurrently)."""
    tmp = tmp_path_factory.mktemp("dist")
    return {"mc": _run_pair(MC, tmp, "mc"), "tune": _run_pair(TUNE, tmp, "tune")}


def test_montecarlo_two_processes_equal_one_process(runs):
    single, multi = runs["mc"]
    a, b = np.load(single / "runs.npz"), np.load(multi / "runs.npz")
    assert a.files == b.files
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert json.loads((multi / "summary.json").read_text())["devices"] == 2
    assert sorted(p.name for p in multi.iterdir()) == sorted(p.name for p in single.iterdir())


def test_tune_two_processes_same_gains(runs):
    single, multi = runs["tune"]
    ga = json.loads((single / "gains.json").read_text())
    gb = json.loads((multi / "gains.json").read_text())
    assert ga["final_values"] == gb["final_values"]
    assert ga["values"] == gb["values"]
    paper = json.loads((multi / "report.json").read_text())["values"]["paper"]
    assert all(gb["final_values"][k] != paper[k] for k in ("k0", "k1"))  # the steps moved
    assert (single / "history.csv").read_text().splitlines()[0] == \
        (multi / "history.csv").read_text().splitlines()[0]
    ha = np.genfromtxt(single / "history.csv", delimiter=",", names=True)
    hb = np.genfromtxt(multi / "history.csv", delimiter=",", names=True)
    for col in ("loss", "grad_norm", "heldout"):
        np.testing.assert_array_equal(ha[col], hb[col], err_msg=col)


@pytest.mark.parametrize("argv, message", [
    (["--coordinator", "nohost"], "--coordinator"),
    (["--coordinator", "h:99999"], "--coordinator"),
    (["--num-processes", "0"], "--num-processes"),
    (["--num-processes", "2", "--process-id", "2"], "--process-id"),
    (["--process-id", "-1"], "--process-id"),
])
@pytest.mark.parametrize("command", ["montecarlo", "tune"])
def test_bad_distributed_options_exit_2(command, argv, message, tmp_path, capsys):
    rc = main([command, "--out", str(tmp_path / "o"), "--no-progress"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("auvjax: error: ") and message in err, err


def test_bad_distributed_env_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("AUVJAX_DISTRIBUTED", "yes")
    rc = main(["montecarlo", "--out", str(tmp_path / "o"), "--no-progress"])
    assert rc == 2 and "AUVJAX_DISTRIBUTED" in capsys.readouterr().err


def test_distributed_env_without_a_cluster_exit_2(tmp_path):
    """``AUVJAX_DISTRIBUTED=1`` where JAX detects no cluster: one line, status 2."""
    env = {k: v for k, v in _env().items()
           if not k.startswith(("SLURM_", "OMPI_", "KUBERNETES_", "JAX_COORDINATOR", "TPU_"))}
    env["AUVJAX_DISTRIBUTED"] = "1"
    p = subprocess.run([sys.executable, "-m", "auvjax", "montecarlo", "--n", "2", "--out",
                        str(tmp_path / "o"), "--no-progress"], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvjax: error: multi-process run:"), \
        p.stderr
