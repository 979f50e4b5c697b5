"""Task families: seeded, versioned pre-/post-disaster sensor layouts with train/test splits.

    >>> from uavbench.tasks import list_tasks, make_task
    >>> task = make_task("uavbench/paper-v0", split="test", index=0)
    >>> task.layout("before").shape, task.layout("after").shape
    ((120, 2), (120, 2))

The families are declared in `uavbench/tasks/families/*.toml` (copies in the top-level
`tasks/`); docs/tasks.md describes them, the disaster models, the splits and the manifest.
"""

from .loader import TaskFileError
from .registry import families, list_tasks, make_task, n_tasks, register_family_file, task_spec
from .render import render_task
from .types import Task, TaskSpec

__all__ = [
    "Task",
    "TaskFileError",
    "TaskSpec",
    "families",
    "list_tasks",
    "make_task",
    "n_tasks",
    "register_family_file",
    "render_task",
    "task_spec",
]
