"""The paper's experiments (Table 1, Fig. 2 sweeps, Fig. 3 obstacles, Figs. 4-5 large run) and ours
beyond it (exploration strategies, a body that changes, SURE_REACH's flexibility):
configurations as dataclasses, a Dask runner, an SQLite results store, and reports."""

from .config import EXPERIMENTS, BodyChange, Exploration, Flexibility, Large, Modular, Obstacles, RunSpec, Sweep, Table1
from .report import report
from .runner import run_experiment
from .store import ResultStore
from .tasks import run_task

__all__ = ["EXPERIMENTS", "BodyChange", "Exploration", "Flexibility", "Large", "Modular", "Obstacles", "ResultStore", "RunSpec", "Sweep", "Table1", "report",
           "run_experiment", "run_task"]
