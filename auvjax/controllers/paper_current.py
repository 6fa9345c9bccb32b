"""``paper-current``: the paper's controller made robust to an unknown ocean current.

(Skeleton: the law follows.)
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from .._checks import concrete
from .base import Controller

__all__ = ["PaperCurrentController", "PaperCurrentParams"]


class PaperCurrentParams(NamedTuple):
    """Parameters of :class:`PaperCurrentController` (all floats, SI units)."""

    k0: float = 1.0
    k1: float = 0.1
    k2: float = 10.0
    k3: float = 1.0
    k4: float = 0.1
    k5: float = 1.0
    k_u: float = 1.0
    gamma: float = 0.01


GAINS = ("k0", "k1", "k2", "k3", "k4", "k5", "k_u", "gamma")


@dataclasses.dataclass(frozen=True)
class PaperCurrentController(Controller):
    """The paper's law with a current estimate (skeleton)."""

    mode: str = "transition"

    def default_params(self, scenario) -> PaperCurrentParams:
        g = scenario.gains
        return PaperCurrentParams(k0=g.k0, k1=g.k1, k2=g.k2, k3=g.k3, k4=g.k4, k5=g.k5,
                                  k_u=g.k_u)

    def __call__(self, t, q, state, path, params, *, lateral_lost=None):
        raise NotImplementedError

    def check(self, scenario, params, options) -> None:
        for key in GAINS:
            a = concrete(getattr(params, key))
            if a is not None and not np.all(a >= 0):
                raise ValueError(f"controller.{key} must be >= 0, got {a}")
