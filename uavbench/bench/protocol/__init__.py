"""What a run is: budget tiers, step meters and metered envs, agent loading and its code fingerprint, the
host an agent lives in, jobs and cells, the phases of one job, the planning of a run. Imports `results` only.
"""

from .host import AgentHost, LocalHost, TrainTasks
from .job import DEFAULT_TASK, Cell, Job, cell_record, failure_record
from .phases import run_job
from .planning import plan_cells

__all__ = ["AgentHost", "LocalHost", "TrainTasks", "DEFAULT_TASK", "Cell", "Job", "cell_record", "failure_record",
           "run_job", "plan_cells"]
