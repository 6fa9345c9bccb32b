"""`auvjax compare` through the command line with its four modes: what each mode must
be (under: no sway force; full: sway force throughout; switch: a jump of tau_v; the
transition: a smooth blend), and the outputs agreeing with each other and with a direct
:func:`auvjax.simulate` of each mode.

20-s horizon at the default dt, as tests/test_cli_simulate.py (the switch at
u = sqrt(u1 u2) = 0.866 m/s is reached at t = 5.2 s).
"""

import contextlib
import dataclasses
import io
import json

import pytest

import auvjax as aj
from auvjax.cli import main
from auvjax.reports import COMPARE_MODES

MODES = ("transition", "switch", "under", "full")


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["compare", "--set", "sim.horizon=20.0", "--no-figures", "--out", str(d)])
    assert rc == 0
    return d, json.loads((d / "compare.json").read_text())


def test_all_four_modes_are_run_and_written(compared):
    d, data = compared
    assert tuple(data) == MODES == COMPARE_MODES
    md = (d / "compare.md").read_text()
    for m in MODES:
        assert f"`{m}`" in md
        assert data[m]["status"] == "ok" and data[m]["t_end"] == pytest.approx(20.0)
    cfg = aj.load_config(files=[d / "config.toml"])
    assert cfg.sim.horizon == 20.0


def test_each_mode_does_what_it_says(compared):
    _, data = compared
    tr, sw, un, fu = (data[m] for m in MODES)
    assert un["effort_v"] == 0.0 and un["max_abs_tau_v"] == 0.0  # f = 1: under-actuated
    assert fu["effort_v"] > 0.0 and fu["max_abs_tau_v"] > 0.0  # f = 0: sway force on
    # the hard switch drops tau_v in one step; the transition (29)-(31) spreads it out
    assert sw["max_dtau_v"] > 3.0 * tr["max_dtau_v"]
    # the blend's sway effort lies between none (under) and always (full)
    assert 0.0 < tr["effort_v"] < fu["effort_v"]


def test_metrics_match_a_direct_simulation(compared):
    _, data = compared
    cfg = aj.load_config(overrides=["sim.horizon=20.0"])
    for m in ("under", "full"):
        ctl = dataclasses.replace(cfg.controller, mode=m)
        sol = aj.simulate(cfg.scenario, cfg.sim, controller=ctl, params=cfg.params)
        ref = aj.compare_metrics(sol, 20.0)
        for k in ("ise_x_e", "ise_y_e", "ise_psi_e", "effort_u", "effort_v", "effort_r",
                  "final_abs_y_e"):
            assert data[m][k] == pytest.approx(ref[k], rel=1e-12), (m, k)


def test_saved_config_reruns_the_comparison(compared, tmp_path):
    """``compare --config DIR/config.toml`` gives the same compare.json, byte for byte."""
    d, _ = compared
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(["compare", "--config", str(d / "config.toml"), "--no-figures",
                   "--out", str(tmp_path)])
    assert rc == 0
    assert (tmp_path / "compare.json").read_bytes() == (d / "compare.json").read_bytes()
