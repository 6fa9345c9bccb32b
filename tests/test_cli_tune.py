"""`auvjax tune` through the command line: a tiny run to completion with every output
checked against the others, and a run stopped by SIGTERM in a subprocess that, resumed,
gives the uninterrupted run's gains exactly.

The training settings are test_tuning's (10-s horizon at dt = 0.05, batch 4, float64),
so the compiled cost is shared; ``[sim]`` is set to the training horizon so that the
report needs no 150-s evaluation.
"""

import csv
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from _pkg import subprocess_env

import auvjax as aj
from _cli import run_cli

# the figures simulate at the training dt, which the stiffness check warns about
pytestmark = pytest.mark.filterwarnings("ignore:sim.dt = 0.05 exceeds")
STEPS = 6
SETTINGS = [
    "tuning.horizon=10.0", "tuning.dt=0.05", "tuning.batch=4", "tuning.heldout=4",
    "tuning.precision=\"float64\"", "tuning.eval_every=2", "tuning.checkpoint_every=1",
    "montecarlo.offset_max=10.0", "montecarlo.heading_min=-1.0",
    "montecarlo.heading_max=1.0", "sim.horizon=10.0", "sim.dt=0.05",
]
ARGS = ["tune", "--steps", str(STEPS), "--no-progress", "--cpu-devices", "1"] + [
    a for s in SETTINGS for a in ("--set", s)]


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune_full")
    rc, out, err = run_cli(ARGS + ["--out", str(d)])
    assert rc == 0, err
    assert "held-out cost" in out
    return d


def _history(d):
    with open(d / "history.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_output_file_is_written_and_consistent(full):
    d = full
    for f in ("gains.toml", "gains.json", "history.csv", "report.json",
              "checkpoint/state.npz", "figures/loss.png", "figures/trajectories.png",
              "figures/efforts.png"):
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    gains = json.loads((d / "gains.json").read_text())
    report = json.loads((d / "report.json").read_text())
    rows = _history(d)
    # history.csv: one row per step, held-out loss every eval_every = 2 steps
    assert [int(r["step"]) for r in rows] == list(range(1, STEPS + 1))
    assert [r["step"] for r in rows if r["heldout"] != ""] == ["2", "4", "6"]
    assert all(math.isfinite(float(r["loss"])) and float(r["grad_norm"]) > 0 for r in rows)
    walls = [float(r["wall"]) for r in rows]
    assert walls == sorted(walls) and report["wall_s"] == pytest.approx(walls[-1])
    # report.json agrees with history.csv and gains.json
    assert report["steps"] == STEPS and report["best_step"] == gains["best_step"]
    assert report["settings"]["steps"] == STEPS and report["settings"]["batch"] == 4
    assert report["values"]["tuned"] == gains["values"]
    assert set(gains["values"]) == set(gains["tuned"]) == set(report["values"]["paper"])
    tuned_J = report["heldout_train_horizon"]["tuned"]["J"]
    paper_J = report["heldout_train_horizon"]["paper"]["J"]
    held = {int(r["step"]): float(r["heldout"]) for r in rows if r["heldout"] != ""}
    if gains["best_step"] == 0:  # no step beat the paper gains: they are kept
        assert tuned_J == pytest.approx(paper_J, rel=1e-12)
        assert all(v >= paper_J for v in held.values())
    else:  # the best held-out step is the one reported, at its recorded cost
        assert tuned_J == pytest.approx(held[gains["best_step"]], rel=1e-9)
        assert held[gains["best_step"]] == min(held.values()) and tuned_J < paper_J
    imp = report["heldout_train_horizon"]["improvement_pct"]["J"]
    assert imp == pytest.approx(100 * (paper_J - tuned_J) / paper_J, rel=1e-9)
    assert "heldout_sim_horizon" not in report  # [sim] horizon = training horizon
    # gains.toml loads back as a config carrying the tuned values
    cfg = aj.load_config(files=[d / "gains.toml"])
    for name, v in gains["values"].items():
        section = "gains" if name.startswith("k") else ("transition" if name in ("u1", "u2")
                                                        else "vehicle")
        assert cfg[section][name] == pytest.approx(v, rel=1e-12), name


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_resume_after_a_kill_gives_the_uninterrupted_gains(sig, full, tmp_path):
    """SIGTERM: checkpoint, one line, exit 143. SIGKILL: nothing handled, the last
    checkpoint (at most checkpoint_every = 1 step old) is what is left. Either way the
    resumed run ends with the uninterrupted run's gains and history."""
    out = tmp_path / "t"
    env = subprocess_env(AUVJAX_CPU_DEVICES="1")  # the auvjax under test (tests/_pkg.py)
    p = subprocess.Popen([sys.executable, "-m", "auvjax", *ARGS, "--no-figures", "--out",
                          str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    ckpt = out / "checkpoint" / "state.npz"
    t0 = time.monotonic()
    while not ckpt.exists():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 300, "no checkpoint written"
        time.sleep(0.02)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=120)
    if sig == signal.SIGTERM:
        lines = [ln for ln in stderr.splitlines() if ln.startswith("auvjax:")]
        assert p.returncode == 143, stderr
        assert lines == [f"auvjax: terminated (SIGTERM); checkpoint in {out / 'checkpoint'} "
                         "(continue with --resume)"], stderr
        assert "Traceback" not in stderr
    else:  # the lock of --out is left, stale: reported, cleared by --force
        assert p.returncode == -signal.SIGKILL
        rc, _, err = run_cli(ARGS + ["--no-figures", "--out", str(out), "--resume"])
        assert rc == 2 and "stale lock" in err and "--force" in err, err
    assert not (out / "gains.json").exists()
    with np.load(ckpt) as z:
        stopped_at = json.loads(str(z["meta"]))["step"]
    assert 1 <= stopped_at < STEPS
    force = ["--force"] if sig == signal.SIGKILL else []
    rc, _, err = run_cli(ARGS + force + ["--no-figures", "--out", str(out), "--resume"])
    assert rc == 0, err
    a = json.loads((full / "gains.json").read_text())
    b = json.loads((out / "gains.json").read_text())
    assert b["values"] == a["values"] and b["theta"] == a["theta"]
    assert b["best_step"] == a["best_step"] and b["final_values"] == a["final_values"]
    ha, hb = _history(full), _history(out)
    for k in ("step", "loss", "grad_norm", "heldout"):
        assert [r[k] for r in hb] == [r[k] for r in ha], k


def test_saved_config_reruns_the_tune(full, tmp_path):
    """``tune --config DIR/config.toml`` (every flag of the first run folded in) redoes
    the tune: the same gains and the same history, timings aside."""
    rc, _, err = run_cli(["tune", "--config", str(full / "config.toml"), "--no-progress",
                        "--no-figures", "--out", str(tmp_path)])
    assert rc == 0, err
    assert (tmp_path / "gains.toml").read_bytes() == (full / "gains.toml").read_bytes()
    a, b = (json.loads((p / "gains.json").read_text()) for p in (full, tmp_path))
    assert a == b
    for k in ("step", "loss", "grad_norm", "heldout"):
        assert [r[k] for r in _history(tmp_path)] == [r[k] for r in _history(full)], k
