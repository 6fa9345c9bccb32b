"""The tuning cost J(θ) over a batch of closed-loop runs, and its gradient.

For run i of a batch (initial state and plant vehicle drawn from ``[montecarlo]``),

    J_i = w_x ∫x_e² dt + w_y ∫y_e² dt + w_ψ ∫ψ_e² dt
          + λ (∫τ_u² dt / τ̄_u² + ∫τ_v² dt / τ̄_v² + ∫τ_r² dt / τ̄_r²)

with the errors (4) [m, m, rad] and the commanded forces (16), (31) [N, N, N m],
integrated over ``[0, horizon]`` by the simulator's running :class:`auvjax.Metrics`
(left Riemann sums on the RK4 grid). Units: J is in ``w · m² s``; with the default
``w = 1 [1/(m² s)]`` per error and λ = 1 [1/s] it is dimensionless.

**Diverged runs.** A diverged run (status != ok: non-finite state, error bound,
u <= 0, RK4 stiffness) stops accumulating its metrics at divergence, so its J_i
would be artificially *small*. It is replaced by the constant ``penalty``:

    J = (1/B) Σ_i [ ok_i J_i + (1 - ok_i) penalty ].

The penalty has no gradient (the optimiser cannot see a cliff), so divergence is
controlled by the held-out selection, which sees it, and reported as
``diverged`` (the fraction of runs). J is piecewise smooth: where no run changes
status, ∇J = (1/B) Σ_{ok} ∇J_i exactly.

**Gradient you can trust.** ∇J_i is computed per run (``vmap`` of ``grad``) and the
batch mean is formed in value space: a run whose status is not ok, or whose
gradient is not finite, contributes 0 and is counted in ``bad_grad``. A NaN in one
run can therefore never reach the update (``0 * nan = nan`` cannot leak through a
mask applied to values, unlike a mask applied to cotangents).

**Devices.** The runs of a batch are independent, so the batch is split over the
available devices with ``shard_map`` (each device returns its runs' terms and
gradients; the mean is taken after). Only the summation order depends on the device
count.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache, partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import PartitionSpec as P

from auvjax import SCHEMA, STATUS, SimOptions, simulate
from auvjax.batch import (batch_devices, batch_jit, cast, fetch_batch, plant_context,
                          plant_of_run, run_dtype, shard_runs)
from auvjax.controllers import default_controller

from ._objective import check_objective, objective, run_weights
from ._sampling import Batch

__all__ = ["CostWeights", "CostAux", "CostModel", "run_cost"]


_TUNING = SCHEMA["tuning"]  # the defaults, written once


class CostWeights(NamedTuple):
    """Weights and normalisers of J (see the module docstring and ``[tuning]``, whose
    defaults these are)."""

    w_x: float = _TUNING["w_x"][0]
    w_y: float = _TUNING["w_y"][0]
    w_psi: float = _TUNING["w_psi"][0]
    lam: float = _TUNING["lambda"][0]
    tau_u_bar: float = _TUNING["tau_u_bar"][0]
    tau_v_bar: float = _TUNING["tau_v_bar"][0]
    tau_r_bar: float = _TUNING["tau_r_bar"][0]
    penalty: float = _TUNING["penalty"][0]


class RunTerms(NamedTuple):
    """Per-run terms: cost J_i, tracking part, normalised effort part, ISEs, status."""

    J: Any
    tracking: Any
    effort: Any
    ise_x_e: Any
    ise_y_e: Any
    ise_psi_e: Any
    ok: Any
    status: Any
    final_x_e: Any
    final_y_e: Any


class CostAux(NamedTuple):
    """Batch summary. Means over the converged runs (NaN-free: 0 if none converged)."""

    J: Any
    tracking: Any
    effort: Any
    ise_x_e: Any
    ise_y_e: Any
    ise_psi_e: Any
    diverged: Any  # fraction of the batch
    bad_grad: Any  # number of converged runs whose gradient was not finite (grad only)
    cvar: Any = None  # CVaR_alpha of the penalised J_i (tuning._objective)
    objective: Any = None  # what the tuner minimises: J (mean) or J + cvar


def run_cost(m, w: CostWeights):
    """``(J_i, tracking_i, effort_i)`` of one run's :class:`auvjax.Metrics`."""
    tracking = w.w_x * m.ise_x_e + w.w_y * m.ise_y_e + w.w_psi * m.ise_psi_e
    effort = (m.effort_u / w.tau_u_bar**2 + m.effort_v / w.tau_v_bar**2
              + m.effort_r / w.tau_r_bar**2)
    return tracking + w.lam * effort, tracking, effort


def _all_finite(tree):
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]))


def objective_args(kind: str, alpha: float):
    """The objective ``(kind, alpha)`` as the arguments of the compiled programs:
    ``(is_cvar, alpha)`` arrays, so that a change of objective is not a recompilation."""
    return np.asarray(kind == "cvar"), np.asarray(alpha, dtype=np.float64)


def _summary(t: RunTerms, w: CostWeights, bad_grad, obj) -> CostAux:
    """Batch summary; ``obj``: :func:`objective_args` (:mod:`tuning._objective`)."""
    is_cvar, alpha = obj
    ok = t.ok.astype(t.J.dtype)
    n = t.J.shape[0]
    n_ok = jnp.sum(ok)
    mean_ok = lambda x: jnp.sum(jnp.where(t.ok, x, 0.0)) / jnp.maximum(n_ok, 1.0)
    J = jnp.sum(jnp.where(t.ok, t.J, w.penalty)) / n
    Jpen = jnp.where(t.ok, t.J, w.penalty)
    cv = objective(Jpen, "cvar", alpha) - jnp.mean(Jpen)
    return CostAux(J=J, tracking=mean_ok(t.tracking), effort=mean_ok(t.effort),
                   ise_x_e=mean_ok(t.ise_x_e), ise_y_e=mean_ok(t.ise_y_e),
                   ise_psi_e=mean_ok(t.ise_psi_e), diverged=1.0 - n_ok / n, bad_grad=bad_grad,
                   cvar=cv, objective=jnp.where(is_cvar, J + cv, J))


class Context(NamedTuple):
    """The fixed inputs of every run of a cost (cast to the runs' dtype): the scenario,
    the controller's base parameters that θ modifies, the plant template and errors."""

    scenario: Any
    params: Any
    template: Any
    errors: Any
    navigation: Any = None


def _navigation(ctx: Context, key_data):
    """The run's navigation: the template with its noise key (``None``: none)."""
    if ctx.navigation is None:
        return None
    if key_data is None:
        raise ValueError("tuning: navigation in the loop needs each run's noise key "
                         "(sample the batch with navigation=True)")
    return ctx.navigation.replace(key=jax.random.wrap_key_data(key_data))


def _run(theta, ini, veh, pl, key, ctx: Context, weights, space, options,
         controller) -> RunTerms:
    sc = ctx.scenario._replace(initial=ini)
    # pl: the run's drawn current, limits, lateral thruster (or None); key: its noise
    plant = plant_of_run(ctx.template, ctx.errors, veh, pl)
    sol = simulate(sc, options, plant, controller, space.apply(theta, ctx.params),
                   navigation=_navigation(ctx, key))
    J, tr, ef = run_cost(sol.metrics, weights)
    m = sol.metrics
    return RunTerms(J=J, tracking=tr, effort=ef, ise_x_e=m.ise_x_e, ise_y_e=m.ise_y_e,
                    ise_psi_e=m.ise_psi_e, ok=sol.status == 0, status=sol.status,
                    final_x_e=sol.final_errors.x_e, final_y_e=sol.final_errors.y_e)


def _per_run_terms(theta, batch, ctx, weights, *, space, options, controller) -> RunTerms:
    f = partial(_run, ctx=ctx, weights=weights, space=space, options=options,
                controller=controller)
    return jax.vmap(f, in_axes=(None, 0, 0, 0, 0))(theta, batch.initial, batch.vehicle,
                                                   batch.plant, batch.keys)


def _population_terms(thetas, batch, ctx, weights, *, space, options, controller) -> RunTerms:
    """Per-run terms of ``P*B`` runs: run ``j`` has its own θ (``thetas`` leading axis
    ``P*B``): a population of ``P`` candidates on one batch of ``B``, flattened."""
    f = partial(_run, ctx=ctx, weights=weights, space=space, options=options,
                controller=controller)
    return jax.vmap(f)(thetas, batch.initial, batch.vehicle, batch.plant, batch.keys)


def _per_run_grads(theta, batch, ctx, weights, *, space, options, controller, mode):
    """``(∇_θ J_i, RunTerms)`` of every run of ``batch``."""

    def one(th, ini, veh, pl, key):
        t = _run(th, ini, veh, pl, key, ctx, weights, space, options, controller)
        return t.J, t

    if mode == "forward":
        # one tangent per tuned parameter, memory flat in the horizon. The Jacobian of
        # the vector of per-run costs: its rows are the per-run gradients. The batch is
        # vmapped before the JVP (not a vmap of per-run jacfwd): JAX then batches the
        # primal program rather than the larger JVP program: 10-15 % less tracing, the
        # same derivatives (central differences check them in tests/test_tuning.py).
        def all_runs(th):
            t = jax.vmap(one, in_axes=(None, 0, 0, 0, 0))(th, batch.initial, batch.vehicle,
                                                          batch.plant, batch.keys)[1]
            return t.J, t

        return jax.jacfwd(all_runs, has_aux=True)(theta)
    # reverse: one cotangent per run, the scan's steps rematerialised
    # (SimOptions.checkpoint)
    return jax.vmap(jax.grad(one, has_aux=True), in_axes=(None, 0, 0, 0, 0))(
        theta, batch.initial, batch.vehicle, batch.plant, batch.keys)


def _sharded(fn, devices: tuple):
    """``fn(theta, batch, ctx, weights)`` with the batch split over ``devices``.

    Runs are independent, so each device takes its slice of the batch and returns its
    runs' values and gradients (``shard_map``, no collective); the batch mean is taken
    after, in :func:`_mean_grad`. With one device this is ``fn`` itself.
    """
    if len(devices) == 1:
        return fn
    return shard_runs(fn, devices, (P(), P("batch"), P(), P())).fn


def _mean_grad(grads, t: RunTerms, weights, obj):
    """Gradient of the objective over the converged runs with a finite gradient (module
    docstring), and the number of converged runs whose gradient was not finite.

    ``mean``: the batch mean; ``cvar``: ``Σ_i w_i ∇J_i`` with ``w_i = ∂(mean + CVaR)/∂J_i``
    at the penalised costs (:func:`tuning._objective.run_weights`). Both are formed (a
    few sums over the batch) and ``obj`` (:func:`objective_args`) selects one."""
    is_cvar, alpha = obj
    fin = jax.vmap(_all_finite)(grads)
    use = t.ok & fin
    n = t.J.shape[0]
    bad = jnp.sum(t.ok & ~fin).astype(jnp.int32)
    mask = lambda gi: use.reshape(use.shape + (1,) * (gi.ndim - 1))  # vector θ entries
    g_mean = jax.tree.map(lambda gi: jnp.sum(jnp.where(mask(gi), gi, 0.0), axis=0) / n, grads)
    w = run_weights(jnp.where(t.ok, t.J, weights.penalty), "cvar", alpha)
    bw = lambda gi: w.reshape((n,) + (1,) * (gi.ndim - 1))  # noqa: E731
    g_cvar = jax.tree.map(lambda gi: jnp.sum(jnp.where(mask(gi), bw(gi) * gi, 0.0), axis=0),
                          grads)
    return jax.tree.map(lambda a, b: jnp.where(is_cvar, b, a), g_mean, g_cvar), bad


class Programs(NamedTuple):
    """The compiled programs of one cost configuration (:func:`_programs`): per-run
    ``terms(theta, batch, ctx, weights)``, per-run ``grads`` (with the terms) and
    ``population(thetas, batch, ctx, weights)`` terms of P candidates."""

    terms: Any
    grads: Any
    population: Any


class Reductions(NamedTuple):
    """The batch reductions of the objective on host arrays (:data:`REDUCE`)."""

    value: Any
    value_and_grad: Any
    population_value: Any


@lru_cache(maxsize=32)
def _programs(space, options, controller, mode, devices: tuple) -> Programs:
    """The compiled per-run ``terms``, ``grads`` and ``population`` terms of one
    configuration, split over ``devices``: each device runs its runs and nothing else,
    no collective (as in :func:`auvjax.run_batch`). The batch reductions run after, on
    the fetched per-run results (:data:`REDUCE`). (A reduction over the sharded
    results inside these programs needs an all-gather at the end of each; with 2 CPU
    devices XLA's runtime was seen to abort the default tune there, one device's
    thread never joining the rendezvous within its 40 s.)"""
    static = dict(space=space, options=options, controller=controller)
    terms = _sharded(partial(_per_run_terms, **static), devices)
    grads = _sharded(partial(_per_run_grads, mode=mode, **static), devices)
    pop_terms = _population_sharded(partial(_population_terms, **static), devices)

    def population(thetas, batch, ctx, weights):
        # P candidates x B runs as one flat batch of P*B runs, split over the devices
        P_ = jax.tree.leaves(thetas)[0].shape[0]
        B = jax.tree.leaves(batch.initial)[0].shape[0]
        rep_t = jax.tree.map(lambda a: jnp.repeat(a, B, axis=0), thetas)
        rep_b = jax.tree.map(lambda a: jnp.tile(a, (P_,) + (1,) * (a.ndim - 1)), batch)
        return pop_terms(rep_t, rep_b, ctx, weights)

    return Programs(terms=batch_jit(terms), grads=batch_jit(grads),
                    population=batch_jit(population))


def _value(t, weights, obj):
    return _summary(t, weights, jnp.int32(0), obj)


def _value_and_grad(gi, t, weights, obj):
    g, bad = _mean_grad(gi, t, weights, obj)
    return _summary(t, weights, bad, obj), g, t


def _population_value(t, weights, obj):
    return jax.vmap(lambda tt: _summary(tt, weights, jnp.int32(0), obj))(t)


#: The batch reductions of the objective (:func:`objective_args` ``obj``, an argument:
#: a mean and a CVaR tune share every compiled program), on host arrays.
REDUCE = Reductions(value=jax.jit(_value), value_and_grad=jax.jit(_value_and_grad),
                    population_value=jax.jit(_population_value))


def _population_sharded(fn, devices: tuple):
    """``fn(thetas, runs, ctx, weights)`` with the runs (and their θ) split over
    ``devices``; the caller picks a device count that divides ``P*B``."""
    if len(devices) == 1:
        return fn
    return shard_runs(fn, devices, (P("batch"), P("batch"), P(), P())).fn


def _arrays(theta):
    """θ as uncommitted JAX arrays on the default device, whatever it came as: NumPy
    leaves (θ0, gains.json), or the optimiser's outputs, which with several devices are
    replicated over the batch mesh. Each kind would otherwise be its own cache entry of
    the same jitted program: a second trace and compile of the gradient at Adam's
    second step (measured: 6 s of tracing and 6 s of compiling with 2 devices). θ is a
    few dozen numbers; the round trip through the host is free."""
    return jax.tree.map(lambda a: jnp.asarray(np.asarray(a)), theta)


#: Gradient modes: ``forward`` (``jax.jacfwd``, cost ~ number of tuned parameters,
#: memory flat in the horizon) and ``reverse`` (``jax.grad`` through the scan, with
#: ``SimOptions.checkpoint`` to rematerialise each step).
GRADIENTS = ("forward", "reverse")


class CostModel:
    """J(θ) of the module docstring for one scenario, parameter space, options.

    Args:
        scenario: the :class:`auvjax.Scenario` of the runs (each run's start replaces
            its ``initial``).
        space: a :class:`tuning.ParamSpace` of the controller's parameters.
        options: :class:`auvjax.SimOptions`; ``save_every`` is forced to None.
        weights: :class:`CostWeights`.
        gradient: ``"forward"`` or ``"reverse"`` (see :data:`GRADIENTS`).
        plant: ``None`` (every run drives the exact model of its sampled vehicle) or a
            :class:`auvjax.RealisticPlant` whose effects (current, limits, lag, lateral
            thruster, failure) every run gets, e.g. ``auvjax.plant_from_config(cfg)``.
            Its ``vehicle`` is replaced per run by the sampled one with
            ``plant_errors`` applied (:func:`auvjax.batch.plant_of_run`).
        plant_errors: ``{Table 1 name: relative error}`` of the plant (``[plant]
            error_*``); ``None``: none.
        devices: the JAX devices a batch is split over (default: all of
            ``jax.devices()``; the ``auvjax`` CLI makes one per CPU core). A batch of
            ``B`` runs uses the largest number of them that divides ``B``.
        controller: the :class:`auvjax.Controller` of every run (default: the paper's).
        params: its base parameters, whose tuned leaves θ replaces (default:
            ``controller.default_params(scenario)``).
        navigation: ``None``, or an :class:`auvjax.navigators.Navigation` (its ``key``
            a placeholder): every run's controller then reads the navigator's estimate,
            with the run's noise key from ``Batch.keys`` (batches drawn with
            ``navigation=True``); the gradient flows through sensors and filter.

    The compiled programs are cached by the static ``space``, ``options``,
    ``controller``, gradient mode and devices (and ``jit`` by batch shape), so two
    models that differ only in their scenario or parameter values, weights or
    objective share them.
    """

    def __init__(self, scenario, space, options: SimOptions, weights: CostWeights,
                 gradient: str = "forward", devices=None, plant=None, plant_errors=None,
                 controller=None, params=None, objective: str = "mean",
                 cvar_alpha: float = 0.1, navigation=None):
        check_objective(objective, cvar_alpha)
        self.obj = (objective, float(cvar_alpha))
        self._obj = objective_args(*self.obj)
        if gradient not in GRADIENTS:
            raise ValueError(f"tuning.gradient must be one of {', '.join(GRADIENTS)}; "
                             f"got {gradient!r}")
        self.devices = tuple(jax.devices() if devices is None else devices)
        if not self.devices:
            raise ValueError("CostModel: devices must not be empty")
        self.scenario, self.space, self.gradient = scenario, space, gradient
        self.weights = CostWeights(**{k: float(w) for k, w in weights._asdict().items()})
        self.options = dataclasses.replace(options, save_every=None)
        self.controller = default_controller() if controller is None else controller
        self.params = self.controller.default_params(scenario) if params is None else params
        dtype = run_dtype(options.precision)
        self.plant = plant
        self.plant_errors = {k: float(v) for k, v in (plant_errors or {}).items()}
        # every run has its own sampled vehicle; checked before tracing
        template, errors = plant_context(plant, self.plant_errors, True, options.dt, dtype)
        self.navigation = navigation
        self._ctx = Context(cast(scenario, dtype), cast(self.params, dtype), template, errors,
                            navigation)
        self._weights = cast(self.weights, dtype)

    def _programs(self, batch: Batch, n_runs=None):
        n = jax.tree.leaves(batch.initial)[0].shape[0] if n_runs is None else n_runs
        return _programs(self.space, self.options, self.controller, self.gradient,
                         tuple(batch_devices(n, self.devices)))

    def population_value(self, thetas, batch: Batch) -> CostAux:
        """:class:`CostAux` of each of ``P`` candidates (``thetas``: a dict like θ with
        leading axis ``P``) on the same ``batch``: one vmapped batch of ``P*B`` runs,
        split over the devices (forward only)."""
        P_ = jax.tree.leaves(thetas)[0].shape[0]
        n = jax.tree.leaves(batch.initial)[0].shape[0]
        t = fetch_batch(self._programs(batch, P_ * n).population(_arrays(thetas), batch,
                                                                 self._ctx, self._weights))
        t = jax.tree.map(lambda a: a.reshape((P_, n) + a.shape[1:]), t)
        return REDUCE.population_value(t, self._weights, self._obj)

    def value(self, theta, batch: Batch) -> CostAux:
        """:class:`CostAux` of θ on ``batch`` (forward only)."""
        return REDUCE.value(fetch_batch(self.run_terms(theta, batch)), self._weights, self._obj)

    def value_and_grad(self, theta, batch: Batch):
        """``(CostAux, ∇_θ J)`` with ∇J a dict like θ."""
        return self.value_grad_terms(theta, batch)[:2]

    def value_grad_terms(self, theta, batch: Batch):
        """``(CostAux, ∇_θ J, RunTerms)``: the gradient and the per-run terms."""
        gi, t = fetch_batch(self._programs(batch).grads(_arrays(theta), batch, self._ctx,
                                                         self._weights))
        return REDUCE.value_and_grad(gi, t, self._weights, self._obj)

    def run_terms(self, theta, batch: Batch) -> RunTerms:
        """Per-run :class:`RunTerms` (leading axis: run), on the devices."""
        return self._programs(batch).terms(_arrays(theta), batch, self._ctx, self._weights)

    def evaluate(self, theta, batch: Batch, converge_tol: float = 0.1) -> dict:
        """A JSON-ready summary of θ on ``batch``: the penalised cost ``J``, means over
        the runs that reached the horizon of ``tracking``, ``effort`` (normalised, without
        λ) and the ISEs, the ``diverged`` fraction, the ``converged`` fraction (reached
        the horizon with final ``|x_e|, |y_e| < converge_tol`` [m]) and counts by status.
        """
        t = jax.tree.map(np.asarray, fetch_batch(self.run_terms(theta, batch)))
        aux = REDUCE.value(t, self._weights, self._obj)  # the summary of value()
        out = {k: float(v) for k, v in aux._asdict().items() if k != "bad_grad"}
        out["cvar_alpha"] = self.obj[1]
        conv = t.ok & (np.abs(t.final_x_e) < converge_tol) & (np.abs(t.final_y_e) < converge_tol)
        out["converged"] = float(np.mean(conv))
        out["n"] = int(t.J.shape[0])
        out["status_counts"] = {name: int(np.sum(t.status == i)) for i, name in enumerate(STATUS)}
        return out
