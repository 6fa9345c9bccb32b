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
minibatch, with the same rules otherwise (:mod:`tuning._search`); both run the same
loop (:mod:`tuning._loop`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, NamedTuple, Optional

import jax
import numpy as np
import optax

from auvjax import SCHEMA, ConfigError, MonteCarlo, SimOptions
from auvjax.batch import check_seed, first_difference
from auvjax.config import controller_spec, navigation_from_config, plant_errors, \
    plant_from_config

from ._cost import GRADIENTS, CostModel, CostWeights
from ._loop import Outcome, checkpoint, drive, initial_state, restore
from ._objective import check_objective
from ._params import ParamSpace, build_space, parse_tune, sections_of, to_python
from ._sampling import batch_sampler, sample_batch
from ._search import check_method, search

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

    def space(self, params, controller=None, scenario=None, mc=None) -> ParamSpace:
        """The :class:`tuning.ParamSpace` of these settings for the base parameters
        ``params`` of ``controller`` (``scenario``, ``mc``: the schedule's speeds)."""
        return build_space(self.tune, params, controller, scenario=scenario, mc=mc,
                           schedule=self.schedule, knots=self.knots,
                           schedule_gains=self.schedule_gains,
                           transition_shape=self.transition_shape,
                           shape_knots=self.shape_knots)

    def weights(self) -> CostWeights:
        return CostWeights(**{k: getattr(self, k) for k in CostWeights._fields})

    def sim_options(self, sim: SimOptions) -> SimOptions:
        """Training-run options: ``[tuning]`` dt/horizon/precision; everything else
        (max_error, control_rate) from ``[sim]``."""
        return dataclasses.replace(sim, dt=self.dt, horizon=self.horizon, save_every=None,
                                   precision=self.precision,
                                   checkpoint=self.remat and self.gradient == "reverse")

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["tune"] = list(self.tune)
        return d


def _check_numbers(t: dict) -> None:
    """The bounds of the ``[tuning]`` numbers (:class:`auvjax.ConfigError` naming the key)."""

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
    check_seed("tuning.seed", t["seed"])
    if t["gradient"] not in GRADIENTS:
        raise ConfigError(f"tuning.gradient must be one of {', '.join(GRADIENTS)}; "
                          f"got {t['gradient']!r}")


def _tuned_names(cfg, tune: str) -> tuple:
    """The tuned names of ``tuning.tune`` for the configured controller: the default
    selection is the controller's own ``[controller]`` keys where it has some (else the
    paper's seven gains)."""
    spec = controller_spec(cfg["controller"]["type"])
    if spec.own_keys and tune == SCHEMA["tuning"]["tune"][0]:
        tune = ",".join(spec.path_of(f"controller.{k}") for k in spec.own_keys
                        if k not in spec.untuned)
    try:
        return tuple(n for n, _ in parse_tune(tune, cfg.params))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _check_space(cfg, s: "TuneSettings") -> None:
    """The schedule and shape keys, and a configuration key for every tuned leaf (where
    ``gains.toml`` will write it), before any work."""
    try:
        space = s.space(cfg.params, cfg.controller, cfg.scenario,
                        MonteCarlo.from_section(cfg.sections.get("montecarlo")))
        sections_of(space.values(space.to_theta(cfg.params), cfg.params), space,
                    controller_spec(cfg["controller"]["type"]).keys, cfg.params)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    try:
        dataclasses.replace(s.sim_options(cfg.sim), precision=None).n_steps  # checks them
    except ValueError as exc:
        # dt and horizon are tuning's own; sim.max_error, sim.control_rate keep their names
        msg = str(exc).replace("sim.dt", "tuning.dt").replace("sim.horizon", "tuning.horizon")
        raise ConfigError(msg) from None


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
    _check_numbers(t)
    t["tune"] = _tuned_names(cfg, t["tune"])
    t["lam"] = t.pop("lambda")
    s = TuneSettings(**t)
    try:
        check_objective(s.objective, s.cvar_alpha)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    check_method(s.method, s.popsize, s.sigma)
    _check_space(cfg, s)
    return s


def make_optimizer(s: TuneSettings):
    """Clip by global norm, then Adam with a cosine-decayed step size."""
    sched = optax.cosine_decay_schedule(s.learning_rate, s.steps, alpha=s.lr_final)
    return optax.chain(optax.clip_by_global_norm(s.clip_norm), optax.adam(sched))


@dataclasses.dataclass
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes:
        settings: the :class:`TuneSettings`; space: the :class:`tuning.ParamSpace`.
        theta / best_theta: final and best held-out log-parameters (dicts of floats).
        values / best_values: the physical values of those.
        baseline: held-out :class:`CostAux` of the starting parameters, as a dict.
        best_heldout: held-out cost of ``best_theta``; ``best_step`` its step.
        history: one dict per step (``step, loss, tracking, effort, diverged, grad_norm,
            heldout, heldout_diverged, wall``); ``heldout`` is NaN between evaluations.
        step: steps done; ``finished``: ``step == steps``.
        model: the :class:`tuning.CostModel`; heldout_batch: the held-out
            :class:`tuning.Batch`; scenario: the runs' scenario; params: the starting
            parameters of the controller (``model.controller``).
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
    params: Any = None


class _Setup(NamedTuple):
    """What a tuning run is made of, built once before the loop (:func:`_setup`)."""

    space: ParamSpace
    model: CostModel
    heldout: Any
    draw: Any
    theta0: dict
    key: Any


def _fingerprint(s: TuneSettings, cfg, controller=None) -> dict:
    secs = {k: v for k, v in cfg.sections.items() if k != "tuning"}
    fp = {"settings": s.as_dict(), "config": json.loads(json.dumps(secs, default=str))}
    if controller is not None:
        fp["controller"] = repr(controller)
    return fp


def _without_steps(fp: dict) -> dict:
    return {**fp, "settings": {k: v for k, v in fp["settings"].items() if k != "steps"}}


def _checkpoint_path(out_dir, resume: bool, fp: dict):
    """The checkpoint file of ``out_dir`` (None: no checkpoints); a resume without a
    checkpoint or with other settings, or a new run over a checkpoint, is refused
    before any work. ``tuning.steps`` may grow on a resume (a finished tune is
    extended; Adam's cosine schedule then spans the new total), not fall below the
    checkpoint's step."""
    ckpt = os.path.join(out_dir, CHECKPOINT) if out_dir else None
    if resume:
        if not ckpt or not os.path.exists(ckpt):
            raise ValueError(f"--resume: no checkpoint at {ckpt!r}")
        with np.load(ckpt, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
        diff = first_difference(_without_steps(meta["fingerprint"]), _without_steps(fp))
        if fp["settings"]["steps"] < meta["step"]:
            raise ValueError(f"--steps {fp['settings']['steps']}: the checkpoint in "
                             f"{out_dir!r} is at step {meta['step']} already; give --steps "
                             f">= {meta['step']} to extend it")
        if diff:
            raise ValueError(
                f"--resume: the checkpoint in {out_dir!r} was written with {diff[0]} = "
                f"{diff[1]!r}, now {diff[2]!r}; use the same settings or a new --out")
    elif ckpt and os.path.exists(ckpt):
        raise ValueError(f"{out_dir!r} already holds a checkpoint; pass --resume to "
                         "continue it, or choose another --out")
    return ckpt


def _setup(cfg, s: TuneSettings, controller, params) -> _Setup:
    """The parameter space, the cost, the held-out batch and the minibatch sampler."""
    sc = cfg.scenario
    mc = MonteCarlo.from_section(cfg.sections.get("montecarlo"))
    space = s.space(params, controller, sc, mc)
    plant = plant_from_config(cfg)
    navigation = navigation_from_config(cfg)
    model = CostModel(sc, space, s.sim_options(cfg.sim), s.weights(), gradient=s.gradient,
                      plant=plant, plant_errors=plant_errors(cfg), controller=controller,
                      params=params, objective=s.objective, cvar_alpha=s.cvar_alpha,
                      navigation=navigation)
    k_held, k_train = jax.random.split(jax.random.key(s.seed))
    # fresh starts, plants (the [montecarlo] plant spreads) and sensor noise in both
    nav = navigation is not None
    return _Setup(space=space, model=model,
                  heldout=sample_batch(k_held, s.heldout, sc, mc, plant, nav),
                  draw=batch_sampler(s.batch, sc, mc, plant, nav), theta0=space.to_theta(params),
                  key=k_train)


def _adam(st: _Setup, s: TuneSettings, *, ckpt, fp, resume, stop_after, progress) -> Outcome:
    """The Adam loop of the module docstring (steps 1-4)."""
    model, tx = st.model, make_optimizer(s)
    opt = {"state": tx.init(st.theta0)}

    @jax.jit
    def update(theta, opt_state, g):
        upd, opt_state = tx.update(g, opt_state, theta)
        return optax.apply_updates(theta, upd), opt_state

    if resume:
        (theta, opt["state"], best), state, _ = restore(ckpt, (st.theta0, opt["state"],
                                                               st.theta0))
        state = state._replace(theta=theta, best_theta=best)
    else:
        baseline = {k: float(v) for k, v in model.value(st.theta0, st.heldout)._asdict().items()}
        state = initial_state(st.theta0, st.key, baseline)

    def advance(theta, batch, sub):
        aux, g = model.value_and_grad(theta, batch)
        theta_next, opt_next = update(theta, opt["state"], g)
        row = dict(loss=float(aux.objective), tracking=float(aux.tracking),
                   effort=float(aux.effort), diverged=float(aux.diverged),
                   bad_grad=int(aux.bad_grad), grad_norm=float(optax.tree.norm(g)))
        return theta_next, row, lambda: opt.update(state=opt_next)

    def save(state_):
        checkpoint(ckpt, state_, fp, (state_.theta, opt["state"], state_.best_theta))

    return drive(model, s, st.heldout, st.draw, state, advance, save, stop_after=stop_after,
                 progress=progress)


def tune(cfg, settings: TuneSettings, out_dir: Optional[str] = None, resume: bool = False,
         stop_after: Optional[int] = None, progress: bool = True,
         controller=None, params=None) -> TuneResult:
    """Run (or resume) the tuning loop of the module docstring.

    Args:
        cfg: a :class:`auvjax.Config` (scenario, ``[montecarlo]``, ``[plant]``, the
            controller and its parameters).
        settings: :class:`TuneSettings`.
        out_dir: directory for ``checkpoint/state.npz`` (None: no checkpoints).
        resume: continue from the checkpoint in ``out_dir``.
        stop_after: stop after this many steps of *this* call (checkpoint written),
            as if interrupted; ``None`` runs to ``settings.steps``.
        progress: show a tqdm bar (loss, held-out loss, gradient norm).
        controller, params: the :class:`auvjax.Controller` of the runs and its starting
            parameters (default: the configured ones, ``cfg.controller`` and
            ``cfg.params``; a controller without ``params``: its defaults). The tuned
            names are leaves of the parameters (:mod:`tuning._params`).
    """
    s = settings
    explicit = controller
    if controller is None:
        controller, params = cfg.controller, cfg.params if params is None else params
    elif params is None:
        params = controller.default_params(cfg.scenario)
    fp = _fingerprint(s, cfg, explicit)
    ckpt = _checkpoint_path(out_dir, resume, fp)  # refused before any work
    st = _setup(cfg, s, controller, params)
    if s.method == "adam":
        out = _adam(st, s, ckpt=ckpt, fp=fp, resume=resume, stop_after=stop_after,
                    progress=progress)
    else:  # CMA-ES / random search (tuning._search), same loop
        base = None if resume else {k: float(v) for k, v in
                                    st.model.value(st.theta0, st.heldout)._asdict().items()}
        out = search(st.model, s, st.heldout, st.draw, st.theta0, base, ckpt=ckpt, fp=fp,
                     resume=resume, stop_after=stop_after, progress=progress)
    vals = lambda th: to_python(st.space.values(th, params))  # noqa: E731
    return TuneResult(settings=s, space=st.space, theta=to_python(out.theta),
                      best_theta=to_python(out.best_theta), values=vals(out.theta),
                      best_values=vals(out.best_theta), baseline=out.baseline,
                      best_heldout=out.best_J, best_step=out.best_step, history=out.history,
                      step=out.step, finished=out.step == s.steps, model=st.model,
                      heldout_batch=st.heldout, scenario=cfg.scenario, params=params)
