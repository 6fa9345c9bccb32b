"""The ``simulate`` job: run one configuration and write its trajectory, summary and figures.

Outputs in ``--out DIR`` (default ``out/simulate``):

``trajectory.npz``
    every field of the controller's trajectory record under its name (an
    :class:`auvjax.PaperTrajectory` for the paper's controller; nested signals as
    ``signals_<name>``), NumPy arrays in the run's precision; samples every
    ``sim.save_every`` steps; after a divergence the samples repeat the frozen last
    valid state, see ``t_end`` in the summary.
``summary.json``
    :func:`auvjax.summarize_run` of the run, plus ``controller`` (its ``[controller] type``),
    ``wall_time_s`` and ``compile_time_s``.
``figures/*.png``
    the counterparts of the paper's Figs. 3-10 (:mod:`auvjax.plots`); for another
    controller, those its record has the signals of (path, errors, velocities, forces).
``config.toml``
    the resolved configuration; ``auvjax simulate --config DIR/config.toml`` reruns it.

Returns the exit status of ``auvjax simulate``: 0 for a run that reached the horizon,
1 for a diverged run (outputs are still written); bad input raises
:class:`auvjax.ConfigError` (exit status 2 on the command line, nothing run).
"""

from __future__ import annotations

import sys
import time
import warnings

import jax
import jax.monitoring
import numpy as np

from .._simulate import simulate
from ..plants.nominal import NominalPlant
from ..config import navigation_from_config, plant_from_config, to_toml
from ..navigators import record_arrays
from ..plots.navigation import plot_navigation_error
from ..plots.paper import write_paper_figures
from ..reports import summarize_run
from ._common import samples, trajectory_arrays
from ._cost import check_cost, simulate_cost
from .._userpaths import prepare_out_dir
from ..outputs import save_npz, write_json, write_text
from .._signals import check_interrupt

__all__ = ["simulate_job"]


def _fmt(x, unit="", spec=".4g"):
    return "never" if x is None else f"{x:{spec}}{unit}"


def _report(summary: dict, outdir) -> str:
    fe, tr, mb, mt, dv = (summary[k] for k in
                          ("final_errors", "transition", "max_abs_beta", "max_abs_tau",
                           "max_dV2"))
    lines = [
        f"status: {summary['status']}  t_end = {_fmt(summary['t_end'], ' s')}  "
        f"(wall {summary.get('wall_time_s', 0):.2f} s, compile {summary.get('compile_time_s', 0):.2f} s)",
        f"final errors: x_e = {_fmt(fe['x_e'], ' m', '.3e')}, y_e = {_fmt(fe['y_e'], ' m', '.3e')}, "
        f"psi_e = {_fmt(fe['psi_e'], ' rad', '.3e')}",
        (f"transition 0 < f < 1: from {_fmt(tr['start'], ' s')} to {_fmt(tr['end'], ' s')} "
         f"(u = {tr['u_start']:.4g} .. {tr['u_end']:.4g} m/s)") if summary["samples"] and tr
        else "transition window: not computed (no trajectory saved)" if tr else
        f"controller: {summary.get('controller', '?')} (its record has no transition factor f)",
        f"max |beta| = {_fmt(mb['value'], ' rad')}"
        + (f" at t = {_fmt(mb['t'], ' s')}" if mb["t"] is not None else ""),
        f"max |tau_u|, |tau_v|, |tau_r| = {_fmt(mt['tau_u'], ' N')}, {_fmt(mt['tau_v'], ' N')}, "
        f"{_fmt(mt['tau_r'], ' N m')}",
        (f"largest V2 step increase = {_fmt(dv['abs'], '', '.3e')} "
         f"({_fmt(dv['rel'], ' of V2(0)', '.3e')})") if dv["V2_0"] or tr else
        "no Lyapunov function reported by the controller",
        f"outputs in {outdir}",
    ]
    return "\n".join(lines)


class _CompileTimer:
    """Sum of JAX's trace, lowering and backend-compile durations while active [s]."""

    EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
              "/jax/core/compile/jaxpr_to_mlir_module_duration",
              "/jax/core/compile/backend_compile_duration")

    def __init__(self):
        self.seconds = 0.0

    def _listen(self, event, duration, **_kw):
        if event in self.EVENTS:
            self.seconds += duration

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._listen)
        return self

    def __exit__(self, *exc):
        try:
            jax.monitoring.unregister_event_duration_listener(self._listen)
        except (AttributeError, AssertionError, ValueError):  # pragma: no cover
            pass
        return False


def simulate_job(cfg, outdir, figures: bool = True, echo=print, yes: bool = False) -> int:
    """Simulate a :class:`auvjax.Config` and write the outputs to ``outdir``.

    Returns the exit status: 0 ok, 1 diverged. A run that cannot fit in memory or on
    disk is refused, one estimated at more than a day needs ``yes``
    (:func:`auvjax.jobs.check_cost`), before anything is compiled.
    """
    if cfg.sim.precision == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)  # main() does this already
    outdir = prepare_out_dir(outdir)  # a bad --out: refused before the run
    plant = plant_from_config(cfg)
    navigation = navigation_from_config(cfg)  # None: the controller reads the true state
    check_cost(simulate_cost(cfg.scenario, cfg.sim, plant, cfg.controller, cfg.params), outdir,
               yes=yes, echo=echo, command="simulate")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        with _CompileTimer() as ct:
            sol = simulate(cfg.scenario, cfg.sim, plant, cfg.controller, cfg.params,
                           navigation=navigation)
            sol = jax.block_until_ready(sol)
        wall = time.perf_counter() - t0
    check_interrupt()  # a Ctrl-C discarded while the run compiled: nothing written
    for w in caught:
        print(f"auvjax: warning: {w.message}", file=sys.stderr)

    summary = summarize_run(sol, cfg.controller, cfg.params,
                            plant if plant is not None else NominalPlant(cfg.scenario.vehicle))
    for line in summary["warnings"]:
        print(f"auvjax: warning: {line}", file=sys.stderr)
    summary["controller"] = cfg["controller"]["type"]
    summary["wall_time_s"] = wall
    summary["compile_time_s"] = ct.seconds
    summary["precision"] = cfg.sim.precision
    written = []
    if sol.trajectory is not None:
        arrays = trajectory_arrays(sol.trajectory)
        nav_arrays = {} if sol.navigation is None else record_arrays(sol.navigation)
        save_npz(outdir / "trajectory.npz", {**arrays, **nav_arrays})
        written.append("trajectory.npz")
    write_json(outdir / "summary.json", summary, allow_nan=False)
    write_text(outdir / "config.toml", to_toml(cfg.sections))
    written += ["summary.json", "config.toml"]
    if figures and sol.trajectory is not None:
        traj = samples(arrays)
        write_paper_figures(traj, cfg.scenario, cfg.params, outdir / "figures", summary)
        if nav_arrays:
            plot_navigation_error(nav_arrays, outdir / "figures" / "navigation_error.png")
        written.append("figures/")
    elif figures:
        echo("no trajectory saved (sim.save_every = none): no trajectory.npz, no figures")
    echo(_report(summary, outdir))
    if summary["diverged"]:
        print(f"auvjax: warning: the run diverged at t = {_fmt(summary['t_end'], ' s')}: "
              f"status {summary['status']!r}, {summary['reason']}; outputs written to {outdir}",
              file=sys.stderr)
        return 1
    return 0
