"""Parameter sweeps: a grid of variations of one scenario, run on a process pool or a Ray cluster.

A sweep varies scenario keys (``--param plant.payload=0,0.5,1``), which controller runs
(``--param controller=gpc-incremental,gpc-full``) and the seed (``--seeds K``: seeds 0..K-1).
The grid is the Cartesian product of the axes in the order given (the first axis varies
slowest, the seed fastest); each element is one *run*. Results are deterministic: the table
(``sweep.csv``) is sorted by the grid order and holds no wall-clock number, so it is byte for
byte the same whatever the engine or the number of workers; the wall-clock numbers go to
``timing.csv``. See ``docs/sweeps.md``.

One module per job:

* :mod:`~scenarios.sweep.grammar`: the value grammar of ``--param KEY=VALUES``;
* :mod:`~scenarios.sweep.grid`: the grid, every variant validated before anything runs;
* :mod:`~scenarios.sweep.engines`: the process pool and Ray, with BLAS pinned to one thread;
* :mod:`~scenarios.sweep.results` and :mod:`~scenarios.sweep.outputs`: the tables and the
  files of a sweep folder (the summary recording itself is written by
  :mod:`scenarios.recording.sweep_summary`);
* :mod:`~scenarios.sweep.execution`: running a grid and writing its folder.
"""

from sliding_star.scenarios.sweep.engines import BLAS_ENV, ENGINES, EngineConfig, default_workers, probe_workers
from sliding_star.scenarios.sweep.execution import RECORD_MODES, execute_run, run, run_folder_name
from sliding_star.scenarios.sweep.grammar import CONTROLLER_AXIS, SWEEPABLE_TABLES, Axis, parse_param, parse_value, split_values
from sliding_star.scenarios.sweep.grid import Grid, Run, SweepSpec, expand
from sliding_star.scenarios.sweep.outputs import csv_text, summary_table, write_outputs, write_summary_recording
from sliding_star.scenarios.sweep.results import TIMING_METRICS, RunOutcome, SweepResult, table_metrics

__all__ = [
    "BLAS_ENV", "CONTROLLER_AXIS", "ENGINES", "RECORD_MODES", "SWEEPABLE_TABLES", "TIMING_METRICS", "Axis",
    "EngineConfig", "Grid", "Run", "RunOutcome", "SweepResult", "SweepSpec", "csv_text",
    "default_workers", "execute_run", "expand", "parse_param", "parse_value", "probe_workers", "run",
    "run_folder_name", "split_values", "summary_table", "table_metrics", "write_outputs", "write_summary_recording",
]
