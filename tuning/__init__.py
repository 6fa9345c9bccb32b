"""Gradient-based tuning of any auvjax controller's parameters with optax (by default
the paper's gains k0-k5, k_u).

The cost J(θ) is a Monte Carlo mean of tracking ISE and normalised control effort
(:mod:`tuning._cost`), θ the unconstrained coordinates of leaves of the controller's
parameter pytree, addressed by path (:mod:`tuning._params`), the optimiser
Adam with clipping, a cosine schedule, held-out selection and exact resume
(:mod:`tuning._optimize`); ``auvjax tune`` runs :func:`run_command` (:mod:`tuning._command`).

Example:
    >>> import jax; jax.config.update("jax_enable_x64", True)
    >>> import auvjax as aj, tuning
    >>> cfg = aj.load_config(overrides=["tuning.steps=2", "tuning.batch=2"])
    >>> res = tuning.tune(cfg, tuning.settings_from_config(cfg))  # doctest: +SKIP
"""

from ._command import loss_figure as loss_figure
from ._command import run_command as run_command
from ._command import write_outputs as write_outputs
from ._cost import CostAux as CostAux
from ._cost import CostModel as CostModel
from ._cost import CostWeights as CostWeights
from ._cost import run_cost as run_cost
from ._optimize import TuneResult as TuneResult
from ._optimize import make_optimizer as make_optimizer
from ._optimize import TuneSettings as TuneSettings
from ._optimize import settings_from_config as settings_from_config
from ._optimize import tune as tune
from ._figures import schedule_figure as schedule_figure
from ._figures import transition_figure as transition_figure
from ._params import DEFAULT_TUNE as DEFAULT_TUNE
from ._params import build_space as build_space
from ._params import sections_of as sections_of
from ._params import tunable_names as tunable_names
from ._params import ParamSpace as ParamSpace
from ._params import parse_tune as parse_tune
from ._objective import OBJECTIVES as OBJECTIVES
from ._objective import cvar as cvar
from ._objective import objective as objective
from ._sampling import PLANT_SPREADS as PLANT_SPREADS
from ._sampling import PlantDraw as PlantDraw
from ._sampling import Batch as Batch
from ._search import METHODS as METHODS
from ._sampling import sample_batch as sample_batch
