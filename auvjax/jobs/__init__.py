"""The jobs behind the commands: each runs a configuration and writes its output
directory, and is a function a notebook can call (the command line, :mod:`auvjax.cli`,
only parses arguments and calls one). ``tune`` is the ``tuning`` package's
:func:`tuning.run_command`."""

from ._animate import animate_job as animate_job
from ._common import devices_used as devices_used
from ._compare import compare_job as compare_job
from ._cost import Cost as Cost
from ._cost import batch_cost as batch_cost
from ._cost import check_cost as check_cost
from ._cost import memory_limit as memory_limit
from ._cost import simulate_cost as simulate_cost
from ._cost import time_limit as time_limit
from ._cost import tune_cost as tune_cost
from ._cost import manoeuvre_cost as manoeuvre_cost
from ._cost import identify_cost as identify_cost
from ._identify import identify_job as identify_job
from ._identify import manoeuvre_job as manoeuvre_job
from ._montecarlo import montecarlo_job as montecarlo_job
from ._simulate import simulate_job as simulate_job
from ._montecarlo import batch_precision as batch_precision
from .._signals import EXIT_FAILURE as EXIT_FAILURE
from .._signals import EXIT_INTERRUPTED as EXIT_INTERRUPTED
from .._signals import EXIT_TERMINATED as EXIT_TERMINATED
from .._signals import Interrupted as Interrupted
from .._signals import check_interrupt as check_interrupt
from .._signals import interrupt_message as interrupt_message
from .._signals import interrupt_status as interrupt_status
from .._signals import sigterm_as_interrupt as sigterm_as_interrupt
