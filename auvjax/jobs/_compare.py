"""The ``compare`` job: the four controller modes, or several controllers, on one plant
condition.

By default it runs ``transition`` (the paper's smooth blend (29)-(31)), ``switch`` (a
hard switch of tau_v at ``u = sqrt(u1 u2)``), ``under`` (f = 1) and ``full`` (f = 0); with
``controllers`` (``auvjax compare --controllers paper,paper-current,ilos-pid``,
:func:`auvjax.controllers_from_config`) it runs those controllers instead, keyed by name.
Both on the scenario and plant of the configuration (``--scenario``, ``--config``,
``--set``); it writes, in ``--out DIR``:

``compare.json``
    ``{mode or controller: metrics}`` (:func:`auvjax.compare_metrics`: the tracking
    ISE, final and late-window errors, peak |u|, |tau_u|, |tau_v|, |tau_r| commanded
    and produced, efforts; JSON-safe, no NaN).
``compare.md``
    the table of those metrics, one column per run, with the plant condition.
``compare_path.png``, ``compare_signals.png``
    the runs overlaid: paths in the plane; for the modes, y_e, psi_e, commanded (solid)
    and produced (dashed) tau_v over the transition, and f against t (the hard switch's
    jump of tau_v shows next to the smooth transition); for controllers, y_e, psi_e,
    u, and tau_u, tau_r commanded (solid) and produced (dashed).
``config.toml``
    the resolved configuration.

A diverged mode is reported (status, t_end) but does not fail the command (exit 0);
bad input exits 2.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings

import jax
import numpy as np
from tqdm.auto import tqdm

from .._errors import ConfigError
from .._simulate import simulate
from ..plants.nominal import NominalPlant
from ..config import (SCHEMA, ConfiguredController, navigation_from_config, plant_from_config,
                      resolved_sections, to_toml)
from ..config.registry import DEFAULT_CONTROLLER, controller_names, controller_spec
from ..plots.compare import write_compare_figures
from ..reports import COMPARE_MODES, compare_metrics, markdown_table, tail_window
from .._userpaths import prepare_out_dir
from ..outputs import write_json, write_text
from .._signals import check_interrupt
from ._cost import check_cost, simulate_cost

__all__ = ["compare_job"]


def _plant_lines(cfg) -> list[str]:
    p = cfg.sections.get("plant", {})
    on = [f"`plant.{k} = {v!r}`" for k, v in p.items() if v != SCHEMA["plant"][k][0]]
    return on or ["nominal plant (the paper's perfect world: exact model, ideal actuators)"]


def _modes_of(cfg, modes) -> dict:
    """``{mode: ConfiguredController}``: the configured controller (the paper's or
    another with the paper's modes) in each of ``modes``, with its parameters;
    ``ConfigError`` if it has no such modes."""
    sec = cfg["controller"]
    if "mode" not in controller_spec(sec["type"]).choices:
        raise ConfigError(f"compare without --controllers runs the paper's modes "
                          f"({', '.join(modes)}), which controller.type = {sec['type']!r} "
                          "does not have: name the controllers to compare with --controllers")
    return {m: ConfiguredController(dataclasses.replace(cfg.controller, mode=m), cfg.params)
            for m in modes}


def compare_job(cfg, outdir=None, figures: bool = True, modes=COMPARE_MODES, echo=print,
                name: str | None = None, controllers: dict | None = None,
                yes: bool = False, progress: bool = False) -> dict:
    """Run the configured controller in the paper's ``modes`` (or ``controllers``,
    ``{name: ConfiguredController}``, e.g. :func:`auvjax.controllers_from_config`) on
    the scenario and plant of ``cfg``; write the outputs if ``outdir``. Without
    ``controllers``, the configured controller must have the paper's modes (``paper``,
    ``paper-current``; another is refused: name the controllers).

    ``progress``: a bar over the runs; ``yes``: start a comparison estimated at more
    than a day (:func:`auvjax.jobs.check_cost`). Returns ``{mode or name: metrics}``
    (:func:`auvjax.compare_metrics`).
    """
    if outdir is not None:
        outdir = prepare_out_dir(outdir)  # a bad --out: refused before the runs
    by_mode = controllers is None
    runs = _modes_of(cfg, modes) if by_mode else dict(controllers)
    if cfg.sim.precision == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    plant = plant_from_config(cfg)
    n = cfg.sim.n_steps
    se = cfg.sim.save_every
    if se is None:  # the comparison needs samples: the largest divisor of n up to 10
        se = max(d for d in range(1, 11) if n % d == 0)
    results, trajs = {}, {}
    opts = dataclasses.replace(cfg.sim, save_every=se)
    first = next(iter(runs.values()))
    check_cost(simulate_cost(cfg.scenario, opts, plant, *first, runs=len(runs)), outdir,
               yes=yes, echo=echo, command="compare")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for mode, (controller, params) in tqdm(runs.items(), desc="compare", unit="run",
                                               disable=not progress, leave=False):
            sol = jax.block_until_ready(simulate(cfg.scenario, opts, plant, controller, params,
                                                 navigation=navigation_from_config(cfg)))
            check_interrupt()
            results[mode] = compare_metrics(
                sol, cfg.sim.horizon, params,
                plant if plant is not None else NominalPlant(cfg.scenario.vehicle))
            trajs[mode] = jax.tree.map(np.asarray, sol.trajectory)
    seen = set()
    for w in caught:
        if str(w.message) not in seen:
            seen.add(str(w.message))
            print(f"auvjax: warning: {w.message}", file=sys.stderr)
    table = markdown_table(results)
    if outdir is not None:
        write_json(outdir / "compare.json", results, allow_nan=False)
        paper = cfg["controller"]["type"] == DEFAULT_CONTROLLER
        what = ("Controller modes" if by_mode and paper else
                f"Modes of controller `{cfg['controller']['type']}`" if by_mode
                else "Controllers")
        ran = ([] if paper and by_mode else
               ["Controllers: " + "; ".join(f"`{k}` = `{c.controller!r}`"
                                            for k, c in runs.items()) + ".", ""])
        head = [f"# {what} compared{f' on scenario `{name}`' if name else ''}", "", *ran,
                "Plant: " + ", ".join(_plant_lines(cfg)) + ".", "",
                f"Horizon {cfg.sim.horizon:g} s, dt = {cfg.sim.dt:g} s, {cfg.sim.precision}; "
                f"peak |u|, the produced peaks and `unproduced` on samples every {se} "
                "steps, the rest every step.", ""]
        notes = ["", "`max_dtau_v` is the largest |tau_v(t+dt) - tau_v(t)|/dt of the commanded "
                 "sway force over the run: the hard switch jumps there (and so does a "
                 "told failure, which forces f to 1), the smooth transition does not. "
                 "`unproduced` is the sway effort the plant did not deliver "
                 "(speed-dependent thruster, saturation, failure). `final abs y_e` is at "
                 "the horizon, the `last min(100 s, T/3)` row the peak over the late "
                 f"window (here the last {tail_window(cfg.sim.horizon):g} s); produced "
                 "forces differ from the commanded ones where the plant saturates.", ""]
        write_text(outdir / "compare.md", "\n".join(head) + "\n" + table + "\n" + "\n".join(notes))
        names = "" if by_mode or not set(runs) <= set(controller_names()) else ",".join(runs)
        write_text(outdir / "config.toml",
                   to_toml(resolved_sections(cfg, {"compare.controllers": names})))
        if figures:
            write_compare_figures(trajs, cfg.scenario, outdir, cfg.sim.horizon,
                                  f" ({name})" if name else "")
    echo(table)
    diverged = [m for m, r in results.items() if r["status"] != "ok"]
    if diverged:
        print("auvjax: warning: diverged: " + ", ".join(
            f"{m} ({results[m]['status']} at t = {results[m]['t_end']} s)" for m in diverged),
            file=sys.stderr)
    if outdir is not None:
        echo(f"outputs in {outdir}")
    return results
