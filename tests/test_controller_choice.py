"""Controllers as a choice of the configuration: ``[controller] type``, its keys from TOML
and ``--set``, ``auvjax controllers``, and ``simulate``/``montecarlo``/``compare``/
``animate`` with each controller.

Every run is 5 s (dt = 0.01 s, saved every 10 steps, float64, nominal plant), so the
runs of one controller share one compiled program; bad input is refused before any
compile.
"""

import json
import tomllib

import jax
import jax.monitoring
import numpy as np
import pytest

import auvjax as aj
from _cli import run_cli
from auvjax import ILOSPIDController, ILOSPIDParams, PaperCurrentController, PaperCurrentParams
from auvjax.config import CONTROLLERS
from auvjax.reports import tail_window

HORIZON = 5.0
SHORT = ["--set", f"sim.horizon={HORIZON}"]
NAMES = ("paper", "paper-current", "ilos-pid")


# --- configuration -----------------------------------------------------------------

def test_default_is_the_paper_controller_as_before():
    cfg = aj.load_config()
    assert cfg["controller"] == {"type": "paper"}
    c = cfg.controller
    assert type(c) is aj.PaperController and c == aj.PaperController()
    assert cfg.params == aj.PaperController().default_params(cfg.scenario)
    under = aj.load_config(overrides=["sim.mode=under", "sim.derivatives=autodiff"])
    assert under.controller == aj.PaperController("under", "autodiff")
    assert under["sim"]["mode"] == "under"  # the paper's options are untouched


def test_type_selects_the_controller_and_its_sim_choices():
    pc = aj.load_config(overrides=["controller.type=paper-current", "sim.mode=under"])
    assert pc.controller == PaperCurrentController(mode="under")
    il = aj.load_config(doc={"controller": {"type": "ilos-pid"}})
    assert il.controller == ILOSPIDController()
    assert il["controller"] == {"type": "ilos-pid", **{
        k: float(v) for k, v in ILOSPIDParams._field_defaults.items()
        if k in CONTROLLERS["ilos-pid"].own_keys}}


def test_keys_from_toml_and_set_reach_the_parameters(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[controller]\ntype = "paper-current"\ngamma = 0.03\n')
    cfg = aj.load_config(files=[f], overrides=["gains.k2=7.0"])
    assert cfg.controller == PaperCurrentController()
    p = cfg.params
    assert isinstance(p, PaperCurrentParams) and p.gamma == 0.03
    assert p.paper.gains.k2 == 7.0  # the paper's gains stay in [gains]
    cfg2 = aj.load_config(files=[f], overrides=["controller.gamma=0.07"])  # --set wins
    assert cfg2.params.gamma == 0.07
    # a key at its default: the registered controller and its default parameters
    same = aj.load_config(overrides=["controller.type=paper-current",
                                     f"controller.gamma={PaperCurrentParams().gamma!r}"])
    assert same.controller == PaperCurrentController()
    assert same.params == PaperCurrentController().default_params(same.scenario)


@pytest.mark.parametrize("name", NAMES)
def test_resolved_config_round_trips(name):
    cfg = aj.load_config(overrides=[f"controller.type={name}"])
    text = aj.to_toml(cfg.sections)
    doc = tomllib.loads(text)
    assert set(doc["controller"]) == {"type", *CONTROLLERS[name].own_keys}
    again = aj.load_config(doc=doc)
    assert again.sections == cfg.sections
    assert again.controller == cfg.controller and again.params == cfg.params


BAD = [
    (["--set", "controller.type=pid9"], "controller.type"),
    (["--set", "controller.type=ilos-pid", "--set", "controller.gamma=0.1"], "controller.gamma"),
    (["--set", "controller.gamma=0.1"], "controller.gamma"),  # paper has no [controller] keys
    (["--set", "controller.type=paper-current", "--set", "controller.gamma=-0.1"],
     "controller.gamma"),
    (["--set", "controller.type=ilos-pid", "--set", "controller.sigma=-1"], "controller.sigma"),
    (["--set", "controller.type=ilos-pid", "--set", "controller.sigma=fast"], "controller.sigma"),
    (["--set", "controller.nosuch=1"], "controller.nosuch"),
    (["--set", "controller.type=ilos-pid", "--set", "sim.mode=under"], "sim.mode"),
    (["--set", "controller.type=paper-current", "--set", "sim.derivatives=autodiff"],
     "sim.derivatives"),
]


@pytest.mark.parametrize("argv,field", BAD, ids=[" ".join(a[1::2]) for a, _ in BAD])
def test_bad_controller_input_refused(argv, field, tmp_path, compiles):
    out = tmp_path / "out"
    rc, _, err = run_cli(["simulate", *SHORT, *argv, "--out", str(out)])
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert lines[0].startswith("auvjax: error: ") and field in lines[0]
    assert not out.exists() and not compiles


def test_cross_controller_key_names_its_owner():
    with pytest.raises(aj.ConfigError, match=r"controller\.gamma .*'paper-current'"):
        aj.load_config(overrides=["controller.type=ilos-pid", "controller.gamma=0.1"])


def test_bad_compare_controllers_refused(tmp_path, compiles):
    for arg, field in (("paper,pid9", "pid9"), ("paper,paper", "twice"), (",", "--controllers")):
        rc, _, err = run_cli(["compare", *SHORT, "--controllers", arg, "--out", str(tmp_path)])
        assert rc == 2 and len(err.strip().splitlines()) == 1 and field in err, err
    # without --controllers, compare runs the paper's modes: ilos-pid has none
    rc, _, err = run_cli(["compare", *SHORT, "--set", "controller.type=ilos-pid",
                        "--out", str(tmp_path)])
    assert rc == 2 and "--controllers" in err
    assert not compiles


# --- auvjax controllers ------------------------------------------------------------

def test_controllers_command_lists_every_parameter():
    rc, out, _ = run_cli(["controllers"])
    assert rc == 0
    for name, params in (("paper-current", PaperCurrentParams), ("ilos-pid", ILOSPIDParams)):
        assert name in out
        for k, v in CONTROLLERS[name].defaults().items():
            assert f"{k}={v:g}" in out
            if k in params._fields:
                assert v == params._field_defaults[k]
    assert "paper" in out and "[gains]" in out


@pytest.mark.parametrize("name", NAMES)
def test_controllers_show_prints_a_loadable_section(name):
    rc, out, _ = run_cli(["controllers", "--show", name])
    assert rc == 0
    block = out.split("[controller]\n", 1)[1].split("\n\n", 1)[0]
    doc = tomllib.loads("[controller]\n" + "\n".join(line.strip() for line in
                                                     block.splitlines()))
    cfg = aj.load_config(doc=doc)  # what it prints is a valid section at the defaults
    assert cfg["controller"] == aj.load_config(overrides=[f"controller.type={name}"])["controller"]
    for key, doc_line in CONTROLLERS[name].own_keys.items():
        assert key in doc["controller"] and doc_line.split()[0] in out
    if name == "paper":
        assert "k2 = 10.0" in out  # the gains it reads, with their defaults


def test_controllers_show_unknown_name():
    rc, _, err = run_cli(["controllers", "--show", "pid9"])
    assert rc == 2 and "controller.type" in err and "ilos-pid" in err


# --- the jobs with each controller -------------------------------------------------

@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare")
    rc, out, err = run_cli(["compare", *SHORT, "--controllers", ",".join(NAMES),
                          "--out", str(d)])
    assert rc == 0, err
    return d, json.loads((d / "compare.json").read_text())


def test_compare_controllers_writes_the_metrics_per_controller(compared):
    d, res = compared
    assert list(res) == list(NAMES)
    md = (d / "compare.md").read_text()
    assert md.startswith("# Controllers compared") and all(f"`{n}`" in md for n in NAMES)
    assert (d / "compare_path.png").stat().st_size > 0
    assert (d / "compare_signals.png").stat().st_size > 0
    new = ("max_abs_u", "max_abs_tau_u", "max_abs_tau_r", "max_abs_tau_u_act",
           "max_abs_tau_r_act", "final_abs_y_e", "tail_max_abs_y_e")
    for name in NAMES:
        assert res[name]["status"] == "ok"
        assert all(isinstance(res[name][k], float) for k in new)
    # with no current the estimate stays at zero and paper-current is the paper's law
    # (the 1e-9 state test is tests/test_currents.py); ilos-pid is another law
    assert res["paper-current"]["ise_y_e"] == pytest.approx(res["paper"]["ise_y_e"], rel=1e-9)
    assert res["ilos-pid"]["ise_y_e"] != pytest.approx(res["paper"]["ise_y_e"], rel=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_compare_metrics_come_from_the_run(compared, name):
    _, res = compared
    cfg = aj.load_config(overrides=[f"sim.horizon={HORIZON}"])
    controller, params = aj.controllers_from_config(cfg, [name])[name]
    sol = aj.simulate(cfg.scenario, cfg.sim, controller=controller,
                      params=params)  # same program
    tr = jax.tree.map(np.asarray, sol.trajectory)
    r = res[name]
    window = tail_window(HORIZON)
    assert window == pytest.approx(HORIZON / 3)
    tail = tr.t >= HORIZON - window - 1e-9
    assert r["tail_max_abs_y_e"] == pytest.approx(np.max(np.abs(tr.y_e[tail])), rel=1e-12)
    assert r["final_abs_y_e"] == pytest.approx(abs(tr.y_e[-1]), rel=1e-9)
    assert r["max_abs_u"] == pytest.approx(np.max(np.abs(tr.u)), rel=1e-12)
    for k in ("tau_u", "tau_r", "tau_u_act", "tau_r_act"):
        assert r[f"max_abs_{k}"] == pytest.approx(np.max(np.abs(getattr(tr, k))), rel=1e-12)
    assert r["ise_y_e"] == pytest.approx(float(sol.metrics.ise_y_e), rel=1e-12)


def _solution(t, y_e, u, t_end=None):
    """A Solution of NumPy arrays (no simulation): a Trajectory with ``y_e``, ``u``
    given, tau_u = 10 u, tau_r = -y_e, produced forces half the commanded ones."""
    z = np.zeros_like(t)
    tr = aj.Trajectory(**{**{k: z for k in aj.Trajectory._fields}, "signals": ()})
    tr = tr._replace(t=t, y_e=y_e, u=u, tau_u=10 * u, tau_r=-y_e, tau_u_act=5 * u,
                     tau_r_act=-0.5 * y_e)
    m = aj.Metrics(**{k: np.float64(0.0) for k in aj.Metrics._fields})
    fe = aj.FrenetErrors(x_e=np.float64(0.0), y_e=np.float64(y_e[-1]), psi_e=np.float64(0.0))
    return aj.Solution(tr, None, (), np.int32(0), np.float64(t[-1] if t_end is None else t_end),
                       m, fe)


@pytest.mark.parametrize("T", [300.0, 150.0, 600.0])
def test_late_window_metric_on_a_known_signal(T):
    # y_e = exp(-t/10) (the approach, large before the window) + a bump of 0.5 m 10 s
    # before the window + a bump of 0.3 m in its middle: the window's peak is the second
    # bump's, far above the final value
    t = np.linspace(0.0, T, int(T * 10) + 1)
    window = min(100.0, T / 3.0)
    tp = T - window / 2
    bump = lambda c, a: a * np.exp(-(((t - c) / 2.5) ** 2))  # noqa: E731
    y_e = np.exp(-t / 10.0) + bump(T - window - 10.0, 0.5) + bump(tp, 0.3)
    u = 2.0 - np.exp(-t)
    r = aj.compare_metrics(_solution(t, y_e, u), T)
    assert r["tail_window_s"] == window == tail_window(T)
    assert r["tail_max_abs_y_e"] == pytest.approx(0.3 + np.exp(-tp / 10.0), rel=1e-9)
    assert r["tail_max_abs_y_e"] > 10 * abs(y_e[-1])
    assert r["final_abs_y_e"] == pytest.approx(abs(y_e[-1]), rel=1e-15)
    assert r["max_abs_u"] == pytest.approx(u[-1], rel=1e-12)
    assert r["max_abs_tau_u"] == pytest.approx(10 * u[-1], rel=1e-12)
    assert r["max_abs_tau_u_act"] == pytest.approx(5 * u[-1], rel=1e-12)
    assert r["max_abs_tau_r"] == pytest.approx(1.0, rel=1e-12)  # y_e(0) = 1
    assert r["max_abs_tau_r_act"] == pytest.approx(0.5, rel=1e-12)
    # a run that stopped before the window has no late-window value
    assert aj.compare_metrics(_solution(t, y_e, u, t_end=T / 2), T)["tail_max_abs_y_e"] is None


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """``simulate`` of ilos-pid with a key set, and of paper-current, via the CLI."""
    base = tmp_path_factory.mktemp("simulate")
    runs = {}
    for name, extra in (("ilos-pid", ["--set", "controller.type=ilos-pid",
                                      "--set", "controller.Delta=8.0"]),
                        ("paper-current", ["--set", "controller.type=paper-current"])):
        d = base / name
        rc, out, err = run_cli(["simulate", *SHORT, *extra, "--out", str(d)])
        assert rc == 0, err
        runs[name] = d
    return runs


@pytest.mark.parametrize("name", ["ilos-pid", "paper-current"])
def test_simulate_any_controller_end_to_end(simulated, name):
    d = simulated[name]
    summary = json.loads((d / "summary.json").read_text())
    assert summary["controller"] == name and summary["status"] == "ok"
    assert summary["transition"] is None and summary["mode"] is None
    with np.load(d / "trajectory.npz") as z:
        a = {k: z[k] for k in z.files}
    assert summary["final_errors"]["y_e"] == pytest.approx(a["y_e"][-1], rel=1e-10)
    assert summary["max_abs_tau"]["tau_r"] == pytest.approx(np.max(np.abs(a["tau_r"])),
                                                            rel=1e-12)
    figs = {p.stem for p in (d / "figures").glob("*.png")}
    assert {"fig04_path", "fig05_errors", "fig06_velocities", "fig09_controls"} <= figs
    assert "fig03_transition" not in figs  # no transition factor f
    assert tomllib.loads((d / "config.toml").read_text())["controller"]["type"] == name


def test_set_controller_key_reaches_the_run(simulated):
    with np.load(simulated["ilos-pid"] / "trajectory.npz") as z:
        y_cli = z["y_e"]
    cfg = aj.load_config(overrides=[f"sim.horizon={HORIZON}"])
    params = ILOSPIDController().default_params(cfg.scenario)._replace(Delta=8.0)
    ref = aj.simulate(cfg.scenario, cfg.sim, controller=ILOSPIDController(), params=params)
    np.testing.assert_allclose(y_cli, np.asarray(ref.trajectory.y_e), rtol=0, atol=1e-12)
    dflt = aj.simulate(cfg.scenario, cfg.sim, controller=ILOSPIDController(),
                       params=params._replace(Delta=ILOSPIDParams().Delta))
    assert np.max(np.abs(np.asarray(dflt.trajectory.y_e) - y_cli)) > 1e-6


def test_animate_from_a_non_paper_run(simulated, tmp_path):
    gif = tmp_path / "a.gif"
    rc, out, err = run_cli(["animate", "--from", str(simulated["ilos-pid"]), "--out", str(gif),
                          "--max-frames", "5"])
    assert rc == 0, err
    assert gif.stat().st_size > 0 and "5 frames" in out


def test_montecarlo_with_a_non_paper_controller(tmp_path):
    d = tmp_path / "mc"
    rc, out, err = run_cli(["montecarlo", *SHORT, "--set", "controller.type=ilos-pid",
                          "--set", "montecarlo.n_trajectories=2", "--n", "4",
                          "--precision", "float64", "--no-progress", "--out", str(d)])
    assert rc == 0, err
    summary = json.loads((d / "summary.json").read_text())
    assert "ILOSPIDController" in summary["controller"] and summary["controller_type"] == "ilos-pid"
    assert (d / "figures" / "spaghetti.png").stat().st_size > 0
    assert tomllib.loads((d / "config.toml").read_text())["controller"]["type"] == "ilos-pid"
    # the batch ran the configured controller: run 0 matches a single simulation of it
    with np.load(d / "runs.npz") as z:
        ini = aj.State(**{f: float(z[f"initial_{f}"][0]) for f in aj.State._fields})
        ise = float(z["metric_ise_y_e"][0])
    cfg = aj.load_config(overrides=[f"sim.horizon={HORIZON}", "sim.save_every=none"])
    sol = aj.simulate(cfg.scenario._replace(initial=ini), cfg.sim,
                      controller=ILOSPIDController())
    assert ise == pytest.approx(float(sol.metrics.ise_y_e), rel=1e-9)


def test_tune_a_non_paper_controller_by_name(tmp_path):
    """``tune`` honours ``[controller] type``: ``--tune`` names ilos-pid's own parameters,
    the runs use that controller, and gains.toml (with its type) loads back into
    ``simulate --config``, giving the tuned values."""
    out = tmp_path / "tune"
    rc, _, err = run_cli(["tune", "--steps", "2", "--batch", "2", "--set", "tuning.heldout=2",
                        "--set", "tuning.horizon=2", "--set", "sim.horizon=2",
                        "--set", "sim.dt=0.02", "--set", "controller.type=ilos-pid",
                        "--tune", "Delta,omega_n", "--no-figures", "--no-progress",
                        "--out", str(out)])
    assert rc == 0, err
    secs = tomllib.loads((out / "gains.toml").read_text())
    assert set(secs) == {"controller"} and secs["controller"]["type"] == "ilos-pid"
    assert set(secs["controller"]) == {"type", "Delta", "omega_n"}
    report = json.loads((out / "gains.json").read_text())
    assert report["tuned"] == ["Delta", "omega_n"]
    cfg = aj.load_config(files=[out / "gains.toml"])
    p = cfg.params
    assert isinstance(p, ILOSPIDParams)
    assert p.Delta == secs["controller"]["Delta"] and p.omega_n == secs["controller"]["omega_n"]
    assert p.sigma == ILOSPIDParams().sigma  # an untuned key keeps its default
    # a paper gain is not a parameter of ilos-pid
    rc, _, err = run_cli(["tune", "--steps", "1", "--set", "controller.type=ilos-pid",
                        "--tune", "k2", "--out", str(tmp_path / "bad")])
    assert rc == 2 and "tuning.tune" in err and "k2" in err
