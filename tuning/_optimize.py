"""The tuning loop: optax Adam on the log-gains, fresh minibatches, held-out selection,
atomic checkpoints and exact resume.

Each step ``k = 1..steps``:

1. ``key, sub = split(key)``; a fresh minibatch of ``batch`` runs is drawn from the
   ``[montecarlo]`` distributions with ``sub``;
2. ``(J, ∇J)`` at the current θ (:class:`tuning._cost.CostModel`); the gradient's
   global norm is clipped to ``clip_norm``; Adam with a cosine-decayed step size
   (``learning_rate`` -> ``learning_rate * lr_final`` over ``steps``) updates θ;
3. every ``eval_every`` steps (and at the last one) the updated θ is scored on the
   fixed held-out batch (drawn once from the seed); the best held-out θ whose diverged
   fraction does not exceed that of the starting gains is kept;
4. every ``checkpoint_every`` steps (and at the last one, at a step limit, and on
   Ctrl-C) ``DIR/checkpoint/state.npz`` is replaced atomically (temp file +
   ``os.replace``) with θ, the optimiser state, the PRNG key, the best θ and the
   history. Resuming restores all of them, so a run stopped and resumed ends with
   exactly the same gains as an uninterrupted one.

The loss, the held-out score and the selection use the ``[tuning] objective`` (the
mean J, or J + CVaR; :mod:`tuning._objective`); minibatches and the held-out batch
draw plants as well as starts (:mod:`tuning._sampling`). ``method = "cmaes"`` or
``"random"`` replaces steps 2 (no gradient) by a population scored on the same
minibatch, with the same rules otherwise (:mod:`tuning._search`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from typing import Any, Optional

import jax
import numpy as np
import optax

from auvjax import (SCHEMA, ConfigError, PaperController, SimOptions, check_options,
                    controller_from_config, first_difference, is_writer, plant_errors,
                    plant_from_config)

from ._checkpoint import load_state, save_state
from ._cost import GRADIENTS, CostModel, CostWeights
from ._objective import check_objective
from ._search import check_method, heldout_best, search
from ._params import TUNABLE, ParamSpace, build_space, controller_names, parse_tune, to_python
from ._sampling import batch_sampler, sample_batch

__all__ = ["TuneSettings", "settings_from_config", "TuneResult", "tune"]

CHECKPOINT = os.path.join("checkpoint", "state.npz")


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """The validated ``[tuning]`` section (see ``auvjax.SCHEMA['tuning']``)."""

    w_x: float
    w_y: float
    w_psi: float
    lam: float
    tau_u_bar: float
    tau_v_bar: float
    tau_r_bar: float
    penalty: float
    horizon: float
    dt: float
    precision: str
    gradient: str
    remat: bool
    batch: int
    steps: int
    seed: int
    learning_rate: float
    lr_final: float
    clip_norm: float
    eval_every: int
    heldout: int
    checkpoint_every: int
    tune: tuple
    objective: str = "mean"
    cvar_alpha: float = 0.1
    method: str = "adam"
    popsize: int = 16
    sigma: float = 0.3
    schedule: str = "none"
    knots: int = 8
    schedule_gains: str = "k0,k1,k2,k3,k4,k5"
    transition_shape: str = "sine"
    shape_knots: int = 8

    def space(self, sc, controller=None, mc=None) -> ParamSpace:
        """The :class:`tuning.ParamSpace` of these settings for base scenario ``sc``."""
        return build_space(self.tune, sc, controller=controller, mc=mc,
                           schedule=self.schedule, knots=self.knots,
                           schedule_gains=self.schedule_gains,
                           transition_shape=self.transition_shape,
                           shape_knots=self.shape_knots)

    def weights(self) -> CostWeights:
        return CostWeights(**{k: getattr(self, k) for k in CostWeights._fields})

    def sim_options(self, sim: SimOptions) -> SimOptions:
        """Training-run options: ``[tuning]`` dt/horizon/precision; everything else
        (mode, max_error, derivatives, ...) from ``[sim]``."""
        return dataclasses.replace(sim, dt=self.dt, horizon=self.horizon, save_every=None,
                                   precision=self.precision,
                                   checkpoint=self.remat and self.gradient == "reverse")

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["tune"] = list(self.tune)
        return d


def settings_from_config(cfg, steps=None, batch=None, seed=None, tune=None,
                         method=None) -> TuneSettings:
    """Validate ``cfg["tuning"]`` (with CLI overrides) into :class:`TuneSettings`.

    Raises :class:`auvjax.ConfigError` naming ``tuning.<key>`` and the value.
    """
    t = dict(cfg.sections["tuning"])
    for k, v in (("steps", steps), ("batch", batch), ("seed", seed), ("tune", tune),
                 ("method", method)):
        if v is not None:
            t[k] = v

    def need(key, ok, what):
        if not ok(t[key]):
            raise ConfigError(f"tuning.{key} must be {what}, got {t[key]!r}")

    for k in ("w_x", "w_y", "w_psi", "lambda"):
        need(k, lambda v: v >= 0, ">= 0")
    if t["w_x"] == t["w_y"] == t["w_psi"] == t["lambda"] == 0:
        raise ConfigError("tuning: all weights w_x, w_y, w_psi, lambda are 0; the cost is 0")
    for k in ("tau_u_bar", "tau_v_bar", "tau_r_bar", "penalty", "learning_rate", "clip_norm"):
        need(k, lambda v: v > 0, "> 0")
    need("lr_final", lambda v: 0 < v <= 1, "in (0, 1]")
    for k in ("batch", "steps", "eval_every", "heldout", "checkpoint_every"):
        need(k, lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
             "an integer >= 1")
    need("seed", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
         "an integer >= 0")
    if t["gradient"] not in GRADIENTS:
        raise ConfigError(f"tuning.gradient must be one of {', '.join(GRADIENTS)}; "
                          f"got {t['gradient']!r}")
    ctl = controller_from_config(cfg)
    valid = controller_names(ctl, cfg.scenario)
    if valid != TUNABLE and t["tune"] == SCHEMA["tuning"]["tune"][0]:
        t["tune"] = ",".join(valid)  # another controller: by default all its float params
    try:
        names = parse_tune(t["tune"], valid)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    s = TuneSettings(
        w_x=t["w_x"], w_y=t["w_y"], w_psi=t["w_psi"], lam=t["lambda"],
        tau_u_bar=t["tau_u_bar"], tau_v_bar=t["tau_v_bar"], tau_r_bar=t["tau_r_bar"],
        penalty=t["penalty"], horizon=t["horizon"], dt=t["dt"], precision=t["precision"],
        gradient=t["gradient"], remat=t["remat"], batch=t["batch"], steps=t["steps"],
        seed=t["seed"], learning_rate=t["learning_rate"], lr_final=t["lr_final"],
        clip_norm=t["clip_norm"], eval_every=t["eval_every"], heldout=t["heldout"],
        checkpoint_every=t["checkpoint_every"], tune=names,
        objective=t["objective"], cvar_alpha=t["cvar_alpha"], method=t["method"],
        popsize=t["popsize"], sigma=t["sigma"], schedule=t["schedule"], knots=t["knots"],
        schedule_gains=t["schedule_gains"], transition_shape=t["transition_shape"],
        shape_knots=t["shape_knots"],
    )
    try:
        check_objective(s.objective, s.cvar_alpha)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    check_method(s.method, s.popsize, s.sigma)
    try:  # schedule / shape keys, before any work
        s.space(cfg.scenario, ctl, cfg.sections.get("montecarlo"))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None

    try:
        check_options(dataclasses.replace(s.sim_options(cfg.sim), precision=None))
    except ValueError as exc:
        raise ConfigError(str(exc).replace("sim.", "tuning.")) from None
    return s


def make_optimizer(s: TuneSettings):
    """Clip by global norm, then Adam with a cosine-decayed step size."""
    sched = optax.cosine_decay_schedule(s.learning_rate, s.steps, alpha=s.lr_final)
    return optax.chain(optax.clip_by_global_norm(s.clip_norm), optax.adam(sched))


@dataclasses.dataclass
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes:
        theta / best_theta: final and best held-out log-parameters (dicts of floats).
        values / best_values: the physical values of those.
        baseline: held-out :class:`CostAux` of the starting (paper) gains, as a dict.
        best_heldout: held-out cost of ``best_theta``; ``best_step`` its step.
        history: one dict per step (``step, loss, tracking, effort, diverged, grad_norm,
            heldout, heldout_diverged, wall``); ``heldout`` is NaN between evaluations.
        step: steps done; ``finished``: ``step == steps``.
    """

    settings: TuneSettings
    space: ParamSpace
    theta: dict
    best_theta: dict
    values: dict
    best_values: dict
    baseline: dict
    best_heldout: float
    best_step: int
    history: list
    step: int
    finished: bool
    model: Any = None
    heldout_batch: Any = None
    scenario: Any = None


def _aux_dict(aux) -> dict:
    return {k: float(v) for k, v in aux._asdict().items()}


def _fingerprint(s: TuneSettings, cfg, controller=None) -> dict:
    secs = {k: v for k, v in cfg.sections.items() if k != "tuning"}
    fp = {"settings": s.as_dict(), "config": json.loads(json.dumps(secs, default=str))}
    if controller is not None:
        fp["controller"] = repr(controller)
    return fp


_save, _load = save_state, load_state  # the checkpoint file (tuning._checkpoint)


def tune(cfg, settings: TuneSettings, out_dir: Optional[str] = None, resume: bool = False,
         stop_after: Optional[int] = None, progress: bool = True,
         controller=None) -> TuneResult:
    """Run (or resume) the tuning loop of the module docstring.

    Args:
        cfg: a :class:`auvjax.Config` (scenario, ``[montecarlo]``, ``[sim]`` mode).
        settings: :class:`TuneSettings`.
        out_dir: directory for ``checkpoint/state.npz`` (None: no checkpoints).
        resume: continue from the checkpoint in ``out_dir``.
        stop_after: stop after this many steps of *this* call (checkpoint written),
            as if interrupted; ``None`` runs to ``settings.steps``.
        progress: show a tqdm bar (loss, held-out loss, gradient norm).
        controller: the :class:`auvjax.Controller` of the runs (default: the configured
            one, :func:`auvjax.controller_from_config`; for the paper's, in ``[sim]
            mode``, the tuned names set the scenario values its default parameters read;
            for another, they are fields of its parameters).
    """
    s = settings
    if controller is None:  # the configured controller ([controller] type), if not the paper's
        configured = controller_from_config(cfg)
        controller = None if isinstance(configured, PaperController) else configured
    ckpt = os.path.join(out_dir, CHECKPOINT) if out_dir else None
    fp = _fingerprint(s, cfg, controller)
    if resume:  # refuse before any work
        if not ckpt or not os.path.exists(ckpt):
            raise ValueError(f"--resume: no checkpoint at {ckpt!r}")
        with np.load(ckpt, allow_pickle=False) as z:
            diff = first_difference(json.loads(str(z["meta"]))["fingerprint"], fp)
        if diff:
            raise ValueError(
                f"--resume: the checkpoint in {out_dir!r} was written with {diff[0]} = "
                f"{diff[1]!r}, now {diff[2]!r}; use the same settings or a new --out")
    elif ckpt and os.path.exists(ckpt):
        raise ValueError(f"{out_dir!r} already holds a checkpoint; pass --resume to "
                         "continue it, or choose another --out")
    sc = cfg.scenario
    mc = cfg.sections.get("montecarlo")
    space = s.space(sc, controller, mc)
    opts = s.sim_options(cfg.sim)
    plant, errors = plant_from_config(cfg), plant_errors(cfg)
    model = CostModel(sc, space, opts, s.weights(), gradient=s.gradient, plant=plant,
                      plant_errors=errors, controller=controller, objective=s.objective,
                      cvar_alpha=s.cvar_alpha)
    tx = make_optimizer(s)
    theta0 = space.to_theta(sc, model.controller)
    opt0 = tx.init(theta0)
    k_held, k_train = jax.random.split(jax.random.key(s.seed))
    # fresh starts and fresh plants (the [montecarlo] plant spreads) in both
    heldout = sample_batch(k_held, s.heldout, sc, mc, plant)
    draw = batch_sampler(s.batch, sc, mc, plant)
    to_f = to_python  # floats, and lists for schedules and shape
    vals = lambda th: to_python(space.values(th, sc))
    if s.method != "adam":  # CMA-ES / random search (tuning._search), same loop rules
        base = None if resume else _aux_dict(model.value(theta0, heldout))
        theta, best_theta, best_J, best_step, history, step, baseline = search(
            model, s, space, heldout, draw, theta0, base, ckpt=ckpt, fp=fp, resume=resume,
            stop_after=stop_after, progress=progress)
        return TuneResult(s, space, to_f(theta), to_f(best_theta), vals(theta),
                          vals(best_theta), baseline, best_J, best_step, history, step,
                          step == s.steps, model, heldout, sc)

    @jax.jit
    def update(theta, opt_state, g):
        upd, opt_state = tx.update(g, opt_state, theta)
        return optax.apply_updates(theta, upd), opt_state

    template = (theta0, opt0, theta0)
    if resume:
        (theta, opt_state, best_theta), key, meta = _load(ckpt, template)
        step, history = meta["step"], meta["history"]
        baseline, best_J, best_step = meta["baseline"], meta["best_heldout"], meta["best_step"]
        history = [{k: (math.nan if v is None else v) for k, v in h.items()} for h in history]
    else:
        theta, opt_state, best_theta, key = theta0, opt0, theta0, k_train
        step, history, best_step = 0, [], 0
        baseline = _aux_dict(model.value(theta0, heldout))
        best_J = baseline["objective"]  # J itself for objective = "mean"

    def save():
        if ckpt is None or not is_writer():  # several processes: process 0 writes
            return
        meta = dict(step=step, history=[{k: (None if isinstance(v, float) and math.isnan(v)
                                             else v) for k, v in h.items()} for h in history],
                    baseline=baseline, best_heldout=best_J, best_step=best_step,
                    fingerprint=fp)
        _save(ckpt, (theta, opt_state, best_theta), key, meta)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=s.steps, initial=step, desc="tune", unit="step", dynamic_ncols=True)
    t0 = time.perf_counter() - (history[-1]["wall"] if history else 0.0)
    done_here = 0
    try:
        while step < s.steps and (stop_after is None or done_here < stop_after):
            key_next, sub = jax.random.split(key)
            batch = draw(sub)
            aux, g = model.value_and_grad(theta, batch)
            gnorm = float(optax.tree.norm(g))
            theta_next, opt_next = update(theta, opt_state, g)
            rec = dict(step=step + 1, loss=float(aux.objective), tracking=float(aux.tracking),
                       effort=float(aux.effort), diverged=float(aux.diverged),
                       bad_grad=int(aux.bad_grad), grad_norm=gnorm, heldout=math.nan,
                       heldout_diverged=math.nan)
            new_best = heldout_best(model, s, heldout, theta_next, step + 1, rec, best_J,
                                    baseline)
            rec["wall"] = time.perf_counter() - t0
            # commit the step (nothing above changed the state)
            theta, opt_state, key, step = theta_next, opt_next, key_next, step + 1
            history.append(rec)
            if new_best:
                best_theta, best_J, best_step = new_best
            done_here += 1
            if step % s.checkpoint_every == 0 or step == s.steps:
                save()
            if bar is not None:
                last_h = next((r["heldout"] for r in reversed(history)
                               if not math.isnan(r["heldout"])), math.nan)
                bar.set_postfix(loss=f"{rec['loss']:.4g}", heldout=f"{last_h:.4g}",
                                gnorm=f"{gnorm:.3g}", refresh=False)
                bar.update(1)
    except KeyboardInterrupt:
        save()
        raise
    finally:
        if bar is not None:
            bar.close()
    save()
    return TuneResult(s, space, to_f(theta), to_f(best_theta), vals(theta), vals(best_theta),
                      baseline, best_J, best_step, history, step, step == s.steps, model,
                      heldout, sc)
