"""System identification: fit the vehicle's Table 1 parameters to logged runs.

The protocol, one concept per module:

:mod:`auvjax.ident.logs`
    the log format (CSV or ``.npz``; columns ``t, x, y, psi, u, v, r, tau_u, tau_v,
    tau_r``, SI units; any subset of the state columns at their own rates; forces held
    from row to row) and its validation: :class:`Log`, :func:`read_log`,
    :func:`write_log`.
:mod:`auvjax.ident.model`
    the fitted model (1)-(2) and the one zero-order-hold RK4 integrator shared by the
    trials and the fit.
:mod:`auvjax.ident.manoeuvres`
    the standard trials (speed steps, turning circle, zig-zag 10/10 and 20/20, PRBS),
    open loop or under a controller, on any :class:`auvjax.Plant`, with sensor noise:
    :func:`run_manoeuvre`, :func:`add_noise`.
:mod:`auvjax.ident.unknowns`
    what can be fitted (Table 1 parameters by leaf path, a constant current, sensor
    biases) and in which coordinates.
:mod:`auvjax.ident.shooting`
    multiple shooting: the segments, the residuals and their Jacobian from JAX.
:mod:`auvjax.ident.lm`
    Levenberg-Marquardt on the materialised Jacobian.
:mod:`auvjax.ident.fit`
    the fit itself: :func:`fit`, :class:`FitResult`.
:mod:`auvjax.ident.report`
    standard errors, correlations, the condition number and the parameters the logs
    cannot identify or separate.

See ``docs/identification.md``.
"""

from .fit import DEFAULT_FREE as DEFAULT_FREE
from .fit import DEFAULT_SEGMENT as DEFAULT_SEGMENT
from .fit import DEFAULT_SIGMA as DEFAULT_SIGMA
from .fit import FitResult as FitResult
from .fit import fit as fit
from .logs import COLUMNS as COLUMNS
from .logs import Log as Log
from .logs import make_log as make_log
from .logs import read_log as read_log
from .logs import write_log as write_log
from .manoeuvres import KINDS as KINDS
from .manoeuvres import Manoeuvre as Manoeuvre
from .manoeuvres import add_noise as add_noise
from .manoeuvres import check_manoeuvre as check_manoeuvre
from .manoeuvres import run_manoeuvre as run_manoeuvre
from .manoeuvres import select_columns as select_columns
