"""``auvjax tune``: gradient tuning of the gains from the command line, and its outputs.

Outputs in ``--out DIR``:

``gains.toml``
    a ``[gains]`` fragment (all seven gains; ``[transition]``/``[vehicle]`` too when
    u1, u2 or L were tuned) that ``auvjax simulate --config DIR/gains.toml`` accepts.
``gains.json``
    the same values, plus the log-parameters and the step they were found at.
``history.csv``
    one row per step: training loss (at θ before the step), its tracking and effort
    parts, diverged fraction, gradient norm, held-out loss (at θ after the step, every
    ``eval_every`` steps), wall time.
``report.json``
    paper (Table 3) vs tuned gains on the held-out batch, at the training horizon and
    at the ``[sim]`` horizon/dt (150 s, 0.01 s by default), and on the paper scenario
    itself: cost, tracking ISE, effort, diverged/converged fractions, improvement [%].
``figures/``
    ``loss.png`` (loss curves), ``trajectories.png`` and ``efforts.png`` (paper vs
    tuned gains on the scenario of the config).
``checkpoint/state.npz``
    the resumable state (``--resume``; a larger ``--steps`` extends a finished tune).
``config.toml``
    the resolved configuration (the ``--steps``, ``--batch``, ``--seed``, ``--tune``,
    ``--method`` flags folded into ``[tuning]``): ``auvjax tune --config
    DIR/config.toml`` redoes the tune.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import time

import jax
import numpy as np

from auvjax import path_point, plant_from_config, simulate, to_toml
from auvjax.batch import is_writer
from auvjax.config import controller_spec, resolved_sections
from auvjax.jobs import check_cost, devices_used, tune_cost
from auvjax.outputs import save_figure, write_json, write_text

from ._cost import CostModel
from ._optimize import settings_from_config, tune
from ._figures import schedule_figures
from ._params import sections_of, to_python
from ._sampling import Batch

__all__ = ["run_command", "write_outputs", "loss_figure"]


def _pct(before, after):
    if before is None or after is None or before == 0:
        return None
    return 100.0 * (before - after) / before


def _json_safe(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def _compare(paper: dict, tuned: dict) -> dict:
    keys = ("J", "cvar", "objective", "tracking", "effort", "ise_x_e", "ise_y_e", "ise_psi_e")
    return {"paper": paper, "tuned": tuned,
            "improvement_pct": {k: _pct(paper[k], tuned[k]) for k in keys}}


def build_report(cfg, result, converge_tol: float) -> dict:
    """Paper vs tuned gains on the held-out batch (training and ``[sim]`` horizons) and
    on the config's scenario."""
    s, model, held = result.settings, result.model, result.heldout_batch
    theta0 = result.space.to_theta(result.params)
    best = result.space.arrays(result.best_theta)  # the structure of theta0: one compile
    rep = {"heldout_train_horizon": _compare(model.evaluate(theta0, held, converge_tol),
                                             model.evaluate(best, held,
                                                            converge_tol))}
    long_opts = dataclasses.replace(cfg.sim, save_every=None, precision=s.precision)
    if (long_opts.dt, long_opts.horizon) != (s.dt, s.horizon):
        lm = CostModel(cfg.scenario, result.space, long_opts, s.weights(),
                       plant=model.plant, plant_errors=model.plant_errors,
                       controller=model.controller, params=result.params,
                       navigation=model.navigation)
        rep["heldout_sim_horizon"] = _compare(lm.evaluate(theta0, held, converge_tol),
                                              lm.evaluate(best, held,
                                                          converge_tol))
    else:
        lm = model
    one = Batch(jax.tree.map(lambda a: jax.numpy.asarray(a)[None], cfg.scenario.initial),
                jax.tree.map(lambda a: jax.numpy.asarray(a)[None], cfg.scenario.vehicle),
                keys=None if model.navigation is None else held.keys[:1])
    rep["scenario"] = _compare(lm.evaluate(theta0, one, converge_tol),
                               lm.evaluate(best, one, converge_tol))
    rep["horizons"] = {"train": [s.dt, s.horizon], "sim": [long_opts.dt, long_opts.horizon]}
    return rep


def loss_figure(result):
    """Loss curves of a :class:`tuning.TuneResult` as a matplotlib Figure (no pyplot
    state): the training minibatch cost per step, the held-out cost where evaluated,
    and the Table 3 gains' held-out cost for reference."""
    from matplotlib.figure import Figure

    h = result.history
    st = np.array([r["step"] for r in h])
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.plot(st, [r["loss"] for r in h], lw=1, label="training minibatch (fresh draw)")
    he = [(r["step"], r["heldout"]) for r in h if not math.isnan(r["heldout"])]
    if he:
        ax.plot(*zip(*he), "o-", label="held-out batch")
    # the tuned objective: J (mean) or J + CVaR (objective = "cvar")
    ax.axhline(result.baseline.get("objective", result.baseline["J"]), color="k", ls="--",
               lw=1, label="paper gains, held-out")
    ax.set_xlabel("step")
    ax.set_ylabel("cost J")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.set_title("auvjax tune: loss")
    return fig


def _figures(cfg, result, figdir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(figdir, exist_ok=True)
    fig = loss_figure(result)
    save_figure(fig, os.path.join(figdir, "loss.png"), dpi=120)

    opts = dataclasses.replace(cfg.sim, save_every=10)
    sc0 = cfg.scenario
    plant = plant_from_config(cfg)  # the [plant] effects, as in training (None: exact)
    ctl, p0 = result.model.controller, result.params
    p1 = floats_of(result.space.apply(result.space.arrays(result.best_theta), p0))
    runs = {"paper (Table 3)": simulate(sc0, opts, plant, ctl, p0),
            "tuned": simulate(sc0, opts, plant, ctl, p1)}
    eta = np.linspace(0.0, float(np.max(np.asarray(runs["tuned"].trajectory.eta))) * 1.05 + 1.0,
                      600)
    p = jax.vmap(lambda e: path_point(sc0.path, e))(jax.numpy.asarray(eta))
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    ax.plot(np.asarray(p.x), np.asarray(p.y), "k--", lw=1, label="path")
    for name, sol in runs.items():
        ax.plot(np.asarray(sol.trajectory.x), np.asarray(sol.trajectory.y), label=name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend()
    ax.set_title("paper vs tuned gains")
    fig.tight_layout()
    save_figure(fig, os.path.join(figdir, "trajectories.png"), dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(4, 1, figsize=(6.4, 7.5), sharex=True)
    for name, sol in runs.items():
        tr = sol.trajectory
        t = np.asarray(tr.t)
        axes[0].plot(t, np.asarray(tr.y_e), label=name)
        axes[1].plot(t, np.asarray(tr.tau_u), label=name)
        axes[2].plot(t, np.asarray(tr.tau_v), label=name)
        axes[3].plot(t, np.asarray(tr.tau_r), label=name)
    for a, lab in zip(axes, ("y_e [m]", "tau_u [N]", "tau_v [N]", "tau_r [N m]")):
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("cross-track error and control efforts")
    fig.tight_layout()
    save_figure(fig, os.path.join(figdir, "efforts.png"), dpi=120)
    plt.close(fig)
    schedule_figures(p0, p1, result.space, figdir)  # k_i(u), f(u) vs the sine


def floats_of(tree):
    """``tree`` with concrete Python floats for its scalar leaves (validation-friendly)."""
    return jax.tree.map(lambda a: float(a) if np.ndim(a) == 0 else a, tree)


def write_outputs(out_dir, cfg, result, converge_tol=0.1, figures=True) -> dict:
    """Write gains.toml, gains.json, history.csv, report.json and figures/ (in process
    0; every process computes the report, whose batches span all of them)."""
    report = build_report(cfg, result, converge_tol)
    if not is_writer():
        return report
    os.makedirs(out_dir, exist_ok=True)
    secs = sections_of(result.best_values, result.space,
                       controller_spec(cfg["controller"]["type"]).keys, result.params)
    if "controller" in secs:  # another controller's keys load back only with its type
        secs["controller"] = {"type": cfg["controller"]["type"], **secs["controller"]}
    write_text(os.path.join(out_dir, "gains.toml"), "# tuned by `auvjax tune` (best held-out "
               f"step {result.best_step} of {result.step})\n" + to_toml(secs))
    write_json(os.path.join(out_dir, "gains.json"),
               {"values": result.best_values, "sections": secs,
                "theta": to_python(result.best_theta), "tuned": list(result.space.names),
                "best_step": result.best_step, "final_values": result.values})
    cols = ["step", "loss", "tracking", "effort", "diverged", "bad_grad", "grad_norm",
            "heldout", "heldout_diverged", "wall"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in result.history:
        w.writerow(["" if isinstance(r[c], float) and math.isnan(r[c]) else r[c] for c in cols])
    write_text(os.path.join(out_dir, "history.csv"), buf.getvalue())
    report.update(settings=result.settings.as_dict(), best_step=result.best_step,
                  steps=result.step, wall_s=result.history[-1]["wall"] if result.history
                  else 0.0, values={"paper": to_python(result.space.values(
                      result.space.to_theta(result.params), result.params)),
                      "tuned": result.best_values})
    write_json(os.path.join(out_dir, "report.json"), _json_safe(report))
    if figures:
        _figures(cfg, result, os.path.join(out_dir, "figures"))
    return report


def run_command(cfg, args) -> int:
    """``auvjax tune`` (its parser is :mod:`auvjax.cli.tune`): tune ``cfg`` with the
    options ``args`` (steps, batch, seed, tune, out, resume, stop_after, no_progress,
    no_figures) and write the outputs."""
    if args.stop_after is not None and args.stop_after < 1:
        raise ValueError(f"--stop-after must be >= 1, got {args.stop_after}")
    settings = settings_from_config(cfg, steps=args.steps, batch=args.batch, seed=args.seed,
                                    tune=args.tune, method=getattr(args, "method", None))
    s = settings
    check_cost(tune_cost(s.batch, s.heldout, s.steps, s.sim_options(cfg.sim), s.gradient,
                         len(s.tune)), args.out, yes=getattr(args, "yes", False),
               command="tune")
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    result = tune(cfg, settings, out_dir=args.out, resume=args.resume,
                  stop_after=args.stop_after, progress=not args.no_progress)
    if not result.finished:
        print(f"stopped after step {result.step} of {settings.steps}; checkpoint in "
              f"{os.path.join(args.out, 'checkpoint')} (continue with --resume)")
        return 0
    tol = cfg.sections.get("montecarlo", {}).get("converge_tol", 0.1)
    rep = write_outputs(args.out, cfg, result, converge_tol=tol, figures=not args.no_figures)
    if is_writer():  # the resolved configuration: --config DIR/config.toml redoes the tune
        flags = {k: getattr(args, k, None) for k in ("steps", "batch", "seed", "tune", "method")}
        write_text(os.path.join(args.out, "config.toml"), to_toml(resolved_sections(
            cfg, {**devices_used(), **{f"tuning.{k}": v for k, v in flags.items()
                                       if v is not None}})))
    h = rep["heldout_train_horizon"]
    print(f"held-out cost: paper {h['paper']['J']:.6g} -> tuned {h['tuned']['J']:.6g} "
          f"({-h['improvement_pct']['J']:+.1f} %), CVaR_{h['tuned']['cvar_alpha']:g} "
          f"{h['paper']['cvar']:.6g} -> {h['tuned']['cvar']:.6g}, diverged "
          f"{h['paper']['diverged']:.3f} -> "
          f"{h['tuned']['diverged']:.3f}; total {time.perf_counter() - t0:.0f} s; "
          f"outputs in {args.out}")
    return 0
