"""A controller with some of its float parameters set: what a ``[controller]`` section
of a configuration (or ``--set controller.<key>=value``) describes.

:class:`Configured` wraps any :class:`auvjax.Controller` whose parameters are a
NamedTuple and replaces top-level fields of its default parameters; everything else
(its state, law, check and record) is the wrapped controller's. Because the values are
part of the (static, hashable) controller, every caller that asks the controller for
its defaults -- :func:`auvjax.simulate`, :func:`auvjax.run_batch`, the tuner's starting
point -- sees the configured numbers; parameters passed explicitly (``params=``) still
win, so gradients and ``vmap`` over them work as for any controller. The values are
static: each new value compiles a new program (to sweep a value, pass ``params``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .base import Controller, ControllerOutput

__all__ = ["Configured"]


@dataclasses.dataclass(frozen=True)
class Configured(Controller):
    """``base`` with ``values = ((field, float), ...)`` replacing those top-level
    fields of ``base.default_params(scenario)`` (a NamedTuple)."""

    base: Controller
    values: tuple = ()

    def __post_init__(self):
        if not isinstance(self.base, Controller):
            raise ValueError(f"Configured: base must be an auvjax.Controller, got "
                             f"{type(self.base).__name__}")
        object.__setattr__(self, "values", tuple((str(k), float(v)) for k, v in self.values))

    def default_params(self, scenario) -> Any:
        params = self.base.default_params(scenario)
        fields = getattr(params, "_fields", ())
        for k, _ in self.values:
            if k not in fields:
                raise ValueError(f"controller.{k} is not a parameter of "
                                 f"{type(self.base).__name__} (its parameters: "
                                 f"{', '.join(fields)})")
        return params._replace(**dict(self.values))

    def init(self, q, params):
        return self.base.init(q, params)

    def __call__(self, t, q, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        return self.base(t, q, state, path, params, lateral_lost=lateral_lost)

    def check(self, scenario, params, options) -> None:
        self.base.check(scenario, params, options)

    def record(self, t, q, out, tau_act):
        return self.base.record(t, q, out, tau_act)
