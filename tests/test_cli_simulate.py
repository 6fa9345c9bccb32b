"""`auvjax simulate`: outputs, their agreement with each other, closed forms, bad input.

The runs go through ``auvjax.cli.main`` in-process (sharing JAX's compile cache) with
a 20-s horizon: every run of this file has the same static shape, so one compile
serves all of them (k_u, max_error are traced leaves). Bad input must be refused
before anything is traced or compiled.
"""

import json
import math
import subprocess
import sys
import types

import numpy as np
import pytest

import auvjax as aj
from auvjax import SCHEMA, summarize_run
from auvjax.controllers.paper import transition_factor, transition_speeds
from auvjax.cli import main
from _cli import run_cli
from _pkg import subprocess_env

HORIZON = 20.0
SHORT = ["--set", f"sim.horizon={HORIZON}"]
FIGURES = ("fig03_transition", "fig04_path", "fig05_errors", "fig06_velocities",
           "fig07_target_speed", "fig08_sideslip", "fig09_controls", "lyapunov")
MAX_ERROR = 50.0


def _load(d):
    summary = json.loads((d / "summary.json").read_text())
    with np.load(d / "trajectory.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return summary, arrays


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three short runs: the paper scenario (with figures), k_u = 0.5, and a forced
    divergence: sim.max_error = 50 m, which |y_e| (47.2 m at t = 0, 55.6 m at 4.2 s)
    crosses early in the run."""
    base = tmp_path_factory.mktemp("simulate")
    res = {}
    for name, extra in (("paper", []),
                        ("ku05", ["--set", "gains.k_u=0.5", "--no-figures"]),
                        ("diverged", ["--set", f"sim.max_error={MAX_ERROR}"])):
        d = base / name
        rc, out, err = run_cli(["simulate", *SHORT, *extra, "--out", str(d)])
        res[name] = (d, rc, out, err)
    return res


def _window_closed_form(k_u, u1=0.5, u2=1.5, u0=0.1, u_d=2.0, k4=0.1):
    """Times where f of (29) leaves 0 and reaches 1 along u(t) = u_d - (u_d - u0) e^(-k4 t).

    sat() in (29) clips at z = k_u (u^2 - u1 u2) / (u (u2 - u1)) = -1 and +1, i.e. at
    the positive roots of k_u u^2 + (u2 - u1) u - k_u u1 u2 = 0 and of
    k_u u^2 - (u2 - u1) u - k_u u1 u2 = 0. A speed u* >= u_d is never reached.
    """
    out = []
    for sign in (+1, -1):
        roots = np.roots([k_u, sign * (u2 - u1), -k_u * u1 * u2])
        u_star = float(roots[roots > 0][0])
        out.append(-math.log((u_d - u_star) / (u_d - u0)) / k4 if u0 < u_star < u_d else None)
    return tuple(out)


def test_closed_form_matches_paper_numbers():
    # the derivation above against notes C1, C3, C4 (paper: [2.4, 13.2] s and 1.8 s)
    start, end = _window_closed_form(1.0)
    assert start == pytest.approx(10 * math.log(1.9 / 1.5), abs=1e-12)
    assert (start, end) == pytest.approx((2.364, 13.350), abs=1e-3)
    start, end = _window_closed_form(0.5)
    assert start == pytest.approx(1.248, abs=1e-3) and end is None
    # the CLI's threshold speeds (notes C3)
    assert transition_speeds(0.5, 1.5, 0.5) == pytest.approx(
        (math.sqrt(1.75) - 1, math.sqrt(1.75) + 1), abs=1e-12)
    assert transition_speeds(0.5, 1.5, 1.0) == pytest.approx((0.5, 1.5), abs=1e-12)


def test_outputs_written(runs):
    d, rc, out, err = runs["paper"]
    assert rc == 0, err
    assert "Traceback" not in err
    for f in ("trajectory.npz", "summary.json", "config.toml"):
        assert (d / f).is_file()
    for name in FIGURES:
        png = d / "figures" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "transition" in out and "max |beta|" in out


def test_npz_holds_every_trajectory_field_in_float64(runs):
    _, arrays = _load(runs["paper"][0])
    assert set(arrays) == set(aj.PaperTrajectory._fields)
    n = round(HORIZON / 0.01) // 10 + 1
    for k, a in arrays.items():
        assert a.shape == (n,), k
        assert a.dtype == np.float64, k  # [sim] precision = float64 honoured
    assert arrays["t"][-1] == pytest.approx(HORIZON, abs=1e-12)


def test_summary_agrees_with_npz(runs):
    summary, a = _load(runs["paper"][0])
    assert summary["status"] == "ok" and summary["diverged"] is False
    assert summary["t_end"] == pytest.approx(a["t"][-1], abs=1e-12)
    i = np.argmax(np.abs(a["beta"]))
    assert summary["max_abs_beta"]["value"] == pytest.approx(abs(a["beta"][i]), rel=1e-12)
    assert summary["max_abs_beta"]["t"] == pytest.approx(a["t"][i], abs=1e-12)
    for k in ("tau_u", "tau_v", "tau_r"):
        assert summary["max_abs_tau"][k] == pytest.approx(np.max(np.abs(a[k])), rel=1e-12)
    for k in ("x_e", "y_e", "psi_e"):  # the final state is the last saved sample
        assert summary["final_errors"][k] == pytest.approx(a[k][-1], rel=1e-10, abs=1e-12)
    dv = summary["max_dV2"]
    assert dv["V2_0"] == pytest.approx(a["V2"][0], rel=1e-12)
    assert dv["rel"] == pytest.approx(dv["abs"] / a["V2"][0], rel=1e-12, abs=1e-300)
    # V2 (13) never increases: per step (summary) and between saved samples (npz)
    assert dv["rel"] <= 1e-9
    assert np.max(np.diff(a["V2"])) <= 1e-9 * a["V2"][0]
    # the window brackets the samples where 0 < f < 1
    tr = summary["transition"]
    inside = a["t"][(a["f"] > 0) & (a["f"] < 1)]
    assert tr["start"] <= inside[0] and inside[-1] <= tr["end"]
    assert np.all(a["f"][a["t"] < tr["start"]] == 0)
    assert np.all(a["f"][a["t"] >= tr["end"]] == 1)
    assert np.all(a["tau_v"][a["t"] >= tr["end"]] == 0)  # tau_v = 0 once under-actuated


@pytest.mark.parametrize("name,k_u", [("paper", 1.0), ("ku05", 0.5)])
def test_transition_window_closed_form(runs, name, k_u):
    d, rc, _, err = runs[name]
    assert rc == 0, err
    summary, _ = _load(d)
    start, end = _window_closed_form(k_u)
    tr = summary["transition"]
    # samples every 0.1 s, refined by linear interpolation of u: error ~ 1e-4 s
    assert tr["start"] == pytest.approx(start, abs=1e-3)
    assert tr["fully_actuated_end"] == pytest.approx(start, abs=1e-3)
    if end is None:
        assert tr["end"] is None
    else:
        assert tr["end"] == pytest.approx(end, abs=1e-3)


def test_config_toml_round_trips(runs):
    d = runs["paper"][0]
    again = aj.load_config(files=[d / "config.toml"])
    assert again.sections == aj.load_config(overrides=[f"sim.horizon={HORIZON}"]).sections
    k05 = aj.load_config(files=[runs["ku05"][0] / "config.toml"])
    assert k05["gains"]["k_u"] == 0.5


def test_diverged_run_still_writes_and_exits_1(runs):
    d, rc, out, err = runs["diverged"]
    assert rc == 1
    assert "warning" in err and "error_bound" in err and "Traceback" not in err
    summary, a = _load(d)
    assert summary["diverged"] is True and summary["status"] == "error_bound"
    assert 0 < summary["t_end"] < HORIZON
    assert summary["reason"]
    assert all(np.all(np.isfinite(v)) for v in a.values())  # frozen, never NaN
    # the run stopped where |y_e| reached the bound (the simulator checks it at the
    # start of each step, so the frozen state may lie one step beyond it) ...
    assert abs(summary["final_errors"]["y_e"]) == pytest.approx(MAX_ERROR, rel=1e-3)
    before = a["t"] < summary["t_end"] - 0.01
    assert np.all(np.abs(a["y_e"][before]) <= MAX_ERROR)
    # ... and the saved samples after it repeat the frozen state
    after = a["t"] > summary["t_end"] + 1e-9
    assert np.all(a["x"][after] == a["x"][after][0])
    assert a["y_e"][after][0] == pytest.approx(summary["final_errors"]["y_e"], rel=1e-12)
    for name in FIGURES:
        assert (d / "figures" / f"{name}.png").is_file(), name
    json.loads((d / "summary.json").read_text(), parse_constant=pytest.fail)


def test_help_documents_every_key(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for section, keys in SCHEMA.items():
        assert f"[{section}]" in text
        for key, (_default, _kind, doc) in keys.items():
            assert f"  {key} = " in text, f"{section}.{key}"
            assert doc in text
    for opt in ("--config", "--set", "--out", "--no-figures", "--scenario"):
        assert opt in text


def test_entry_point_help_subprocess():
    p = subprocess.run([sys.executable, "-m", "auvjax", "simulate", "--help"],
                       env=subprocess_env(),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "[gains]" in p.stdout and "k_u = " in p.stdout


BAD = [
    (["--set", "gains.k2=0"], "gains.k2"),
    (["--set", "gains.k1=-0.1"], "gains.k1"),
    (["--set", "gains.k_u=0"], "gains.k_u"),
    (["--set", "gains.k_u=-1"], "gains.k_u"),
    (["--set", "transition.u1=1.5"], "transition.u1"),
    (["--set", "transition.u1=2.0"], "transition.u1"),
    (["--set", "sim.dt=0"], "sim.dt"),
    (["--set", "sim.dt=-0.01"], "sim.dt"),
    (["--set", "sim.dt=5", "--set", "sim.horizon=1"], "sim.dt"),
    (["--set", "sim.horizon=0"], "sim.horizon"),
    (["--set", "sim.horizon=-10"], "sim.horizon"),
    (["--set", "gains.k1=nan"], "gains.k1"),
    (["--set", "initial.x=inf"], "initial.x"),
    (["--set", "vehicle.m=nan"], "vehicle.m"),
    (["--set", "initial.u=0"], "initial.u"),
    (["--set", "initial.u=-0.5"], "initial.u"),
    (["--set", "vehicle.L=0"], "vehicle.L"),
    (["--set", "vehicle.L=-2"], "vehicle.L"),
    (["--set", "vehicle.X_udot=-100"], "m_u"),  # m_u = 285 >= m_v = 265, condition (20)
    (["--set", "nosuch.k=1"], "nosuch"),
    (["--set", "gains.k9=1"], "gains.k9"),
    (["--set", "gains.k1=fast"], "gains.k1"),
    (["--set", "sim.save_every=1.5"], "sim.save_every"),
]


def _check_refused(argv, field, tmp_path, capsys, compiles):
    out = tmp_path / "out"
    rc = main(["simulate", *argv, "--out", str(out)])
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2, cap.err
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("auvjax: error: ")
    assert field in lines[0]
    assert "Traceback" not in cap.err
    assert not out.exists()  # nothing run, nothing written
    assert not compiles
    return lines[0]


@pytest.mark.parametrize("argv,field", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_refused(argv, field, tmp_path, capsys, compiles):
    _check_refused(argv, field, tmp_path, capsys, compiles)


def test_unknown_key_lists_valid_keys(tmp_path, capsys, compiles):
    msg = _check_refused(["--set", "gains.k9=1"], "gains.k9", tmp_path, capsys, compiles)
    for key in SCHEMA["gains"]:
        assert key in msg


def test_unknown_section_lists_sections(tmp_path, capsys, compiles):
    msg = _check_refused(["--set", "nosuch.k=1"], "nosuch", tmp_path, capsys, compiles)
    for section in ("vehicle", "gains", "sim"):
        assert section in msg


@pytest.mark.parametrize("text,field", [
    ('[gains]\nk1 = "fast"\n', "gains.k1"),
    ("[sim]\nhorizon = true\n", "sim.horizon"),
    ("[path]\na = 3.0\n", "path.a"),
    ("[nosuch]\nk = 1\n", "nosuch"),
    ("[gains]\nk1 = \n", "not valid TOML"),
    ("[gains\nk1 = 1\n", "not valid TOML"),
])
def test_bad_config_file_refused(text, field, tmp_path, capsys, compiles):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    msg = _check_refused(["--config", str(cfg)], field, tmp_path, capsys, compiles)
    assert "bad.toml" in msg or field in msg


def test_unreadable_config_file_refused(tmp_path, capsys, compiles):
    missing = tmp_path / "missing.toml"
    _check_refused(["--config", str(missing)], "missing.toml", tmp_path, capsys, compiles)
    folder = tmp_path / "adir.toml"
    folder.mkdir()
    _check_refused(["--config", str(folder)], "adir.toml", tmp_path, capsys, compiles)


def _fake_solution(t, u, f, status=0, t_end=None, **metrics):
    """A Solution built from NumPy arrays (no simulation): u, f given, the rest zero."""
    n = len(t)
    fields = {k: np.zeros(n) for k in aj.PaperTrajectory._fields}
    fields.update(t=t, u=u, f=f, beta=np.sin(t), tau_v=np.cos(t))
    m = {k: np.float64(0.0) for k in aj.Metrics._fields}
    m.update(V2_0=np.float64(2.0))
    m.update(metrics)
    final_out = types.SimpleNamespace(x_e=np.float64(0.1), y_e=np.float64(-0.2),
                                      psi_e=np.float64(0.3))
    return aj.Solution(aj.PaperTrajectory(**fields), None, final_out, np.int32(status),
                       np.float64(t[-1] if t_end is None else t_end), aj.Metrics(**m))


@pytest.mark.parametrize("k_u", [1.0, 0.5, 2.0])
def test_summarize_interpolates_threshold_crossings(k_u):
    # u linear in t: the interpolated crossings of the (29) thresholds are exact
    t = np.arange(0.0, 30.0, 0.7)
    u = 0.1 + 0.1 * t
    params = aj.PaperParams(gains=aj.Gains(k_u=k_u))
    f = np.asarray(transition_factor(u, params.transition, k_u))
    s = summarize_run(_fake_solution(t, u, f), params=params)
    lo, hi = transition_speeds(0.5, 1.5, k_u)
    assert s["transition"]["start"] == pytest.approx((lo - 0.1) / 0.1, abs=1e-9)
    assert s["transition"]["end"] == pytest.approx((hi - 0.1) / 0.1, abs=1e-9)
    assert s["max_abs_beta"]["value"] == pytest.approx(np.max(np.abs(np.sin(t))), rel=1e-15)


def test_summarize_modes_and_json_safety():
    t = np.linspace(0.0, 10.0, 11)
    u = 0.1 + 0.2 * t
    full = summarize_run(_fake_solution(t, u, np.zeros_like(t)), aj.PaperController(mode="full"))
    assert full["transition"]["start"] is None and full["transition"]["end"] is None
    under = summarize_run(_fake_solution(t, u, np.ones_like(t)), aj.PaperController(mode="under"))
    assert under["transition"]["start"] == 0.0 and under["transition"]["end"] == 0.0
    # a hard switch at sqrt(u1 u2): f jumps 0 -> 1 between the bracketing samples
    f = (u >= math.sqrt(0.75)).astype(float)
    sw = summarize_run(_fake_solution(t, u, f), aj.PaperController(mode="switch"))
    assert sw["transition"]["start"] == pytest.approx((math.sqrt(0.75) - 0.1) / 0.2, abs=1e-12)
    assert sw["transition"]["end"] == sw["transition"]["start"]
    # NaN/inf never reach the summary; samples after t_end are ignored
    bad = summarize_run(_fake_solution(t, u, np.zeros_like(t), status=1, t_end=4.0,
                                       max_dV2=np.float64(np.nan), V2_0=np.float64(np.inf)))
    assert bad["diverged"] is True and bad["status"] == "non_finite"
    assert bad["max_dV2"]["abs"] is None and bad["max_dV2"]["V2_0"] is None
    assert bad["max_abs_tau"]["tau_v"] == pytest.approx(np.max(np.abs(np.cos(t[t <= 4]))))
    json.dumps(bad, allow_nan=False)


def test_saved_config_reruns_the_run_bit_for_bit(runs, tmp_path):
    """``simulate --config DIR/config.toml`` redoes the run: the same trajectory.npz,
    byte for byte, and the same summary (its timings aside)."""
    d = runs["ku05"][0]
    rc, _, err = run_cli(["simulate", "--config", str(d / "config.toml"), "--no-figures",
                        "--out", str(tmp_path / "again")])
    assert rc == 0, err
    assert (tmp_path / "again" / "trajectory.npz").read_bytes() == \
        (d / "trajectory.npz").read_bytes()
    timing = ("wall_time_s", "compile_time_s")
    a, b = (json.loads((p / "summary.json").read_text()) for p in (d, tmp_path / "again"))
    assert {k: v for k, v in a.items() if k not in timing} == \
        {k: v for k, v in b.items() if k not in timing}
