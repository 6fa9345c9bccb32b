"""System identification (auvjax.ident, `auvjax manoeuvre`, `auvjax identify`).

Short logs (20 s at 10 Hz, 4 RK4 steps a row) with few distinct shapes: the fits share
compiled programs through the module fixtures.
"""

import json

import jax
import numpy as np
import pytest

import auvjax as aj
from auvjax import ident
from auvjax.cli import main
from auvjax.ident import shooting

jax.config.update("jax_enable_x64", True)

TRUE = aj.VehicleParams()
N_SUB = 4
KINDS3 = ("turning-circle", "zigzag-10", "speed-steps")


def _start(names, factor=1.3):
    return TRUE._replace(**{n: getattr(TRUE, n) * factor for n in names})


@pytest.fixture(scope="module")
def logs():
    plant = aj.NominalPlant(TRUE)
    return [ident.run_manoeuvre(ident.Manoeuvre(kind=k, duration=20.0, n_sub=N_SUB), plant)
            for k in KINDS3]


@pytest.fixture(scope="module")
def default_fit(logs):
    return ident.fit(logs, start=_start(ident.DEFAULT_FREE), n_sub=N_SUB)


def test_noiseless_recovery_to_1e6_from_30_percent_off(default_fit):
    res = default_fit
    assert res.converged and not res.held and res.warnings == ()
    assert set(res.names) == set(ident.DEFAULT_FREE)
    fitted = res.vehicle
    for q in ("m_u", "m_v", "m_r"):
        assert abs(getattr(fitted, q) / getattr(TRUE, q) - 1) < 1e-6, q
    for n in ("X_u", "Y_v", "N_r", "X_uu", "Y_vv", "N_rr"):
        assert abs(getattr(fitted, n) / getattr(TRUE, n) - 1) < 1e-6, n
    assert np.all(np.isfinite(res.se)) and np.isfinite(res.condition)
    assert np.allclose(np.diag(res.correlation), 1.0)


def test_mass_and_added_mass_named_not_separable(logs):
    names = ("m",) + ident.DEFAULT_FREE
    res = ident.fit(logs, free=names, start=_start(ident.DEFAULT_FREE), n_sub=N_SUB)
    assert "m" in res.held and "m" not in res.names
    assert "m, X_udot, Y_vdot are not separable" in res.held["m"]
    assert "only m_u = m - X_udot and m_v = m - Y_vdot act" in res.held["m"]
    assert abs(res.vehicle.m_u / TRUE.m_u - 1) < 1e-6  # what acts is still identified


def test_missing_sway_columns_names_what_it_cannot_identify():
    # surge trials logged by a DVL that gives u only: no sway (v, x, y) and no yaw
    plant = aj.NominalPlant(TRUE)
    logs = [ident.select_columns(ident.run_manoeuvre(ident.Manoeuvre(
        kind="speed-steps", duration=20.0, n_sub=N_SUB, tau_u=f), plant), ("u",))
        for f in (100.0, 150.0, 200.0)]  # three logs of one shape: the fit is compiled
    assert logs[0].measured == ("u",)
    res = ident.fit(logs, start=_start(ident.DEFAULT_FREE), n_sub=N_SUB)
    assert set(res.held) == {"Y_vdot", "N_rdot", "Y_v", "N_r", "Y_vv", "N_rr"}, res.held
    assert all("not identifiable" in w for w in res.held.values())
    assert res.converged and res.names == ("X_udot", "X_u", "X_uu")
    for n in res.names:
        assert abs(getattr(res.vehicle, n) / getattr(TRUE, n) - 1) < 1e-6, n
    assert res.vehicle.Y_v == _start(ident.DEFAULT_FREE).Y_v  # held at its start value


def test_current_and_sensor_biases_recovered_and_a_position_bias_named():
    # trials in a steady current on the realistic plant, logged with a heading and a
    # surge-speed bias: the fit recovers the vehicle, the current and both biases; a
    # bias of x is a shift of the unknown start, and is named as such
    current = aj.Current(speed=0.15, direction=0.7)
    plant = aj.RealisticPlant(TRUE, current=current)
    bias = {"psi": 0.02, "u": 0.01}
    logs = [ident.add_noise(ident.run_manoeuvre(ident.Manoeuvre(
        kind=k, duration=20.0, n_sub=N_SUB), plant), {}, bias=bias) for k in KINDS3]
    names = ident.DEFAULT_FREE + ("current", "bias.psi", "bias.u", "bias.x")
    res = ident.fit(logs, free=names, start=_start(ident.DEFAULT_FREE), n_sub=N_SUB)
    assert res.converged and set(res.held) == {"bias.x"}, res.held
    assert "not separable from the logs' unknown initial states" in res.held["bias.x"]
    for n in ident.DEFAULT_FREE:
        assert abs(getattr(res.vehicle, n) / getattr(TRUE, n) - 1) < 1e-6, n
    vx, vy = current.speed * np.cos(current.direction), current.speed * np.sin(current.direction)
    np.testing.assert_allclose(res.current, (vx, vy), rtol=1e-6)
    assert res.bias.keys() == bias.keys()
    for c, b in bias.items():
        assert abs(res.bias[c] / b - 1) < 1e-6, c
    # the same logs without the current and the biases in the model: flagged, not hidden
    res = ident.fit(logs, start=_start(ident.DEFAULT_FREE), n_sub=N_SUB)
    assert any("times the stated noise" in w for w in res.warnings), res.warnings


def test_jacobian_equals_autodiff_and_finite_differences(logs):
    # the segment-by-segment Jacobian against jax.jacfwd of the whole residual vector and
    # against central differences, with every kind of unknown (Table 1, current, biases)
    names = ident.DEFAULT_FREE + ("current.V_x", "current.V_y", "bias.psi", "bias.u")
    seg, _ = shooting.segments(logs, ident.DEFAULT_SEGMENT)
    seg = jax.tree.map(jax.numpy.asarray, seg)
    P = len(names)
    d = shooting.Data(seg, TRUE, -np.ones(P), np.full(P, 0.1), np.ones(6) * 0.05)
    theta = np.concatenate([np.log(np.abs([getattr(TRUE, n) for n in names[:9]])) + 0.1,
                            [0.5, -0.3, 0.2, 0.1]])
    y = (theta, 0.1 * np.ones(seg.node0.shape))
    J = np.asarray(shooting.jacobian(y, d, names, N_SUB))
    flat, unravel = jax.flatten_util.ravel_pytree(y)
    res = jax.jit(lambda f: shooting.residuals(unravel(f), d, names, N_SUB)[0])
    J_ad = np.asarray(jax.jit(jax.jacfwd(res))(flat))
    np.testing.assert_allclose(J, J_ad, rtol=1e-10, atol=1e-10 * np.abs(J_ad).max())
    for j in (0, 4, 8, 9, 11, 12, P + 3, P + 11):  # parameters and node states
        h = 1e-6
        e = np.zeros_like(flat)
        e[j] = h
        fd = np.asarray(res(flat + e) - res(flat - e)) / (2 * h)
        assert np.allclose(J[:, j], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max()), j


def test_csv_npz_round_trip(logs, tmp_path):
    lg = ident.add_noise(ident.select_columns(logs[0], ("x", "y", "psi", "r")), {"r": 0.01})
    st = lg.state.copy()
    st[::3, 3] = np.nan  # psi at its own rate
    lg = lg._replace(state=st)
    for ext in ("csv", "npz"):
        back = ident.read_log(ident.write_log(lg, tmp_path / f"log.{ext}"))
        assert back.measured == ("x", "y", "psi", "r")
        np.testing.assert_array_equal(back.t, lg.t)
        np.testing.assert_array_equal(back.tau, lg.tau)
        np.testing.assert_array_equal(np.isnan(back.state), np.isnan(lg.state))
        np.testing.assert_array_equal(np.nan_to_num(back.state), np.nan_to_num(lg.state))


def test_zero_order_hold(logs):
    lg = logs[1]
    k = 57
    tk, tk1 = lg.t[k], lg.t[k + 1]
    held = ident.logs.force_at(lg, np.array([tk, 0.5 * (tk + tk1), tk1 - 1e-9, tk1]))
    np.testing.assert_array_equal(held[:3], np.repeat(lg.tau[k][None], 3, 0))
    np.testing.assert_array_equal(held[3], lg.tau[k + 1])
    # the trial integrates exactly that: one row by the model under tau[k] reproduces it
    from auvjax.ident.model import hold_step, vehicle_rhs
    z1 = hold_step(lambda t, z, u: vehicle_rhs(TRUE, z, u), tk, tk1, lg.state[k], lg.tau[k], N_SUB)
    np.testing.assert_allclose(np.asarray(z1), lg.state[k + 1], rtol=1e-12, atol=1e-12)


BAD = [
    ("t,u,tau_u\n0,1,0\n0.1,1,0\n0.1,1,0\n", "column 't', row 3: time 0.1 does not increase"),
    ("t,u,tau_u\n0,1,0\n0.1,1,\n", "column 'tau_u', row 2: missing or non-finite force"),
    ("t,tau_u,tau_r\n0,1,0\n0.1,1,0\n", "no state column"),
    ("t,u,speed\n0,1,0\n0.1,1,0\n", "unknown column 'speed'"),
    ("t,u\n0,1\n0.1,abc\n", "column 'u', row 2: not a number"),
]


@pytest.mark.parametrize("text,msg", BAD, ids=[m.split(":")[0][:20] for _, m in BAD])
def test_bad_logs_one_line_exit_2(tmp_path, capsys, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    out = tmp_path / "fit"
    assert main(["identify", "--log", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and msg in err and str(p) in err, err
    assert not out.exists()


def test_bad_options_exit_2(logs, tmp_path, capsys):
    p = ident.write_log(logs[0], tmp_path / "a.csv")
    for argv, msg in [(["--free", "X_u,Q"], "'Q' is not a Table 1 parameter"),
                      (["--sigma", "u=-1"], "--sigma u: must be > 0"),
                      (["--segment", "0"], "--segment must be > 0")]:
        assert main(["identify", "--log", str(p), "--out", str(tmp_path / "o"), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and msg in err, err
        assert not (tmp_path / "o").exists()
    assert main(["manoeuvre", "--kind", "zigzag-15", "--out", str(tmp_path / "m.csv")]) == 2
    assert main(["manoeuvre", "--noise", "q=1", "--out", str(tmp_path / "m.csv")]) == 2
    assert not (tmp_path / "m.csv").exists()


def test_cli_manoeuvre_then_identify(tmp_path, capsys):
    paths = []
    for k in KINDS3:
        p = tmp_path / f"{k}.npz"
        assert main(["manoeuvre", "--kind", k, "--duration", "20", "--n-sub", str(N_SUB),
                     "--out", str(p)]) == 0
        paths.append(p)
    start = tmp_path / "start.toml"
    start.write_text("[vehicle]\n" + "".join(f"{n} = {getattr(TRUE, n) * 1.3!r}\n"
                                            for n in ident.DEFAULT_FREE))
    out = tmp_path / "fit"
    argv = ["identify", "--config", str(start), "--n-sub", str(N_SUB), "--out", str(out),
            "--no-progress"]
    for p in paths:
        argv += ["--log", str(p)]
    assert main(argv) == 0
    rep = json.loads((out / "fit.json").read_text())
    assert rep["converged"] and rep["warnings"] == []
    assert abs(rep["estimates"]["X_u"] / TRUE.X_u - 1) < 1e-6
    assert len(rep["correlation"]) == len(ident.DEFAULT_FREE)
    assert (out / "figures" / "correlation.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    cfg = aj.load_config(files=[out / "vehicle.toml"])  # loadable by simulate/tune
    assert abs(cfg.scenario.vehicle.Y_vv / TRUE.Y_vv - 1) < 1e-6


def test_cli_manoeuvre_under_a_controller(tmp_path):
    # a closed-loop trial: the controller's command plus the zig-zag's excitation, from
    # the scenario's start; the log is in the one format and differs from the open loop
    closed, open_ = tmp_path / "closed.csv", tmp_path / "open.csv"
    common = ["--kind", "zigzag-10", "--duration", "10", "--n-sub", "2"]
    assert main(["manoeuvre", *common, "--controller", "ilos-pid", "--out", str(closed)]) == 0
    assert main(["manoeuvre", *common, "--out", str(open_)]) == 0
    lc, lo = ident.read_log(closed), ident.read_log(open_)
    start = aj.load_config().scenario.initial
    np.testing.assert_allclose(lc.state[0], [start.x, start.y, start.psi, start.u, start.v,
                                             start.r])
    assert np.ptp(lc.tau[:, 0]) > 0 and np.ptp(lo.tau[:, 0]) == 0  # the controller's speed loop
    assert np.all(np.isfinite(lc.state)) and not np.allclose(lc.tau[:, 2], lo.tau[:, 2])
