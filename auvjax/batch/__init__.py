"""Batches of independent runs (Monte Carlo): the typed specification and sampling, the
plant of each run, devices, running, resumable chunks, statistics."""

from .._checks import MAX_SEED as MAX_SEED
from .._checks import check_seed as check_seed
from .._options import cast as cast
from .._options import run_dtype as run_dtype
from .chunks import ChunkStore as ChunkStore
from .chunks import first_difference as first_difference
from .devices import DEFAULT_MAX_CHUNK as DEFAULT_MAX_CHUNK
from .devices import batch_devices as batch_devices
from .devices import batch_jit as batch_jit
from .devices import cpu_vector_width as cpu_vector_width
from .devices import default_cpu_devices as default_cpu_devices
from .devices import fetch_batch as fetch_batch
from .devices import init_distributed as init_distributed
from .devices import is_writer as is_writer
from .devices import set_cpu_devices as set_cpu_devices
from .devices import ShardedRuns as ShardedRuns
from .devices import shard_runs as shard_runs
from .plants import PLANT_SPREADS as PLANT_SPREADS
from .plants import PlantContext as PlantContext
from .plants import PlantDraw as PlantDraw
from .plants import apply_draw as apply_draw
from .plants import check_plant_spreads as check_plant_spreads
from .plants import plant_context as plant_context
from .plants import plant_of_run as plant_of_run
from .plants import sample_plant_draws as sample_plant_draws
from .run import BatchResult as BatchResult
from .run import RunOutcome as RunOutcome
from .run import Trajectories as Trajectories
from .run import batch_trajectories as batch_trajectories
from .run import run_batch as run_batch
from .sampling import MonteCarlo as MonteCarlo
from .sampling import sample_runs as sample_runs
from .stats import summarize_batch as summarize_batch
