"""Every argument of the `uavbench` command checked before anything is written: argument types, then the
names that need the registries (tiers, tasks, families, agents, indices inside a split).

    >>> p.add_argument("--seeds", nargs="+", type=SEED)       # an int >= 0, else exit 2 naming --seeds
    >>> p.set_defaults(checks=[tier_arg("tier"), tasks_arg("tasks"), indices_arg("indices", "tasks")])

A bad value exits 2 with one line, `uavbench CMD: error: argument --seeds: ...`, what is wrong and
what is allowed, before the handler runs: no store, leaderboard or submission folder is made.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any, Callable, NoReturn

__all__ = ["OneLineParser", "BadArgument", "SEED", "INDEX", "POSITIVE_INT", "NON_NEGATIVE_INT", "POSITIVE_FLOAT",
           "NON_NEGATIVE_FLOAT", "NAME", "EXISTING_PATH", "run_checks", "tier_arg", "tasks_arg", "family_arg",
           "agents_arg", "indices_arg", "index_arg", "Check"]

#: A check of the parsed arguments: raises `BadArgument` naming the argument.
Check = Callable[[argparse.Namespace], None]


class BadArgument(ValueError):
    """An argument that is well-formed but names nothing that exists (an unknown task, an index past the split)."""

    def __init__(self, flag: str, message: str) -> None:
        super().__init__(f"argument {flag}: {message}")
        self.flag = flag


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message.strip().splitlines()[0]} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


class _Number:
    """An argparse `type` that parses a number of `kind` and checks it with `ok`; its `__name__` is `what`
    (argparse names the type in some messages)."""

    def __init__(self, kind: type, what: str, ok: Callable[[Any], bool]) -> None:
        self.kind, self.what, self.ok = kind, what, ok
        self.__name__ = what

    def __call__(self, text: str) -> Any:
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {self.what}, got {text!r}") from None
        if self.kind is float and value != value:  # NaN
            raise argparse.ArgumentTypeError(f"must be {self.what}, got {text!r}")
        if not self.ok(value):
            raise argparse.ArgumentTypeError(f"must be {self.what}, got {text!r}")
        return value


def _number(kind: type, what: str, ok: Callable[[Any], bool]) -> Callable[[str], Any]:
    return _Number(kind, what, ok)


SEED = _number(int, "an integer >= 0 (a seed)", lambda v: v >= 0)
INDEX = _number(int, "an integer >= 0 (an index inside the split)", lambda v: v >= 0)
POSITIVE_INT = _number(int, "an integer >= 1", lambda v: v >= 1)
NON_NEGATIVE_INT = _number(int, "an integer >= 0", lambda v: v >= 0)
POSITIVE_FLOAT = _number(float, "a finite number > 0", lambda v: 0 < v < float("inf"))
NON_NEGATIVE_FLOAT = _number(float, "a finite number >= 0", lambda v: 0 <= v < float("inf"))
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")


def NAME(text: str) -> str:  # noqa: N802 - used as an argparse type, like the constants above
    """A name that becomes a folder: 1-64 letters, digits, '.', '_', '-', not first; no path separator."""
    if not _NAME.match(text):
        raise argparse.ArgumentTypeError(f"must be 1-64 letters, digits, '.', '_' or '-' (not first; no '/'), "
                                         f"got {text!r}")
    return text


def EXISTING_PATH(text: str) -> Path:  # noqa: N802
    """A path that must exist already (read, never made)."""
    path = Path(text)
    if not text or not path.exists():
        raise argparse.ArgumentTypeError(f"{text!r}: no such folder or file (it must exist)")
    return path


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def tier_arg(dest: str) -> Check:
    """The tier `dest` names must exist (None is allowed: the default)."""
    def check(args: argparse.Namespace) -> None:
        from ..bench.protocol.tiers import TIERS

        value = getattr(args, dest)
        if value is not None and value not in TIERS:
            raise BadArgument(_flag(dest), f"unknown tier {value!r}; tiers are {', '.join(TIERS)}")
    return check


def _known_task(flag: str, task_id: str) -> None:
    from ..tasks import task_spec

    try:
        task_spec(task_id)
    except (KeyError, ValueError) as exc:
        message = str(exc.args[0]) if exc.args else str(exc)
        hint = "" if "uavbench tasks" in message else " (`uavbench tasks` lists them)"
        raise BadArgument(flag, message + hint) from None


def tasks_arg(dest: str, flag: str | None = None) -> Check:
    """Every task id in `dest` (one id or a list; None: the default) must be registered."""
    def check(args: argparse.Namespace) -> None:
        value = getattr(args, dest)
        for task_id in [value] if isinstance(value, str) else (value or []):
            _known_task(flag or _flag(dest), task_id)
    return check


def family_arg(dest: str) -> Check:
    """Every family in `dest` (one name or a list; None: all) must be registered."""
    def check(args: argparse.Namespace) -> None:
        from ..tasks import families

        value = getattr(args, dest)
        known = [f.family for f in families()]
        for name in [value] if isinstance(value, str) else (value or []):
            if name not in known:
                raise BadArgument(_flag(dest), f"unknown family {name!r}; families are {', '.join(known)}")
    return check


def agents_arg(dest: str, flag: str | None = None) -> Check:
    """Every agent reference in `dest` must name an agent: a registered name or entry point, an existing
    'file.py:Class', an importable 'package.module:Class' (checked without importing the agent)."""
    def check(args: argparse.Namespace) -> None:
        from ..bench.protocol.loading import check_agent_refs

        value = getattr(args, dest)
        refs = [value] if isinstance(value, str) else list(value or [])
        try:
            check_agent_refs(refs)
        except ValueError as exc:
            raise BadArgument(flag or _flag(dest), str(exc)) from None
    return check


def _split_size(task_id: str, split: str) -> int:
    from ..tasks import n_tasks

    return int(n_tasks(task_id, split))


def indices_arg(dest: str, tasks_dest: str) -> Check:
    """Every test index in `dest` must be inside the test split of every task of `tasks_dest` (default: the
    default task; or of `--family`'s variants), checked after them."""
    def check(args: argparse.Namespace) -> None:
        from ..bench.protocol.job import DEFAULT_TASK

        indices = getattr(args, dest) or []
        tasks = getattr(args, tasks_dest, None) or [DEFAULT_TASK]
        if getattr(args, "family", None):
            from ..tasks import families

            tasks = [v.task_id for f in families() if f.family == args.family for v in f.variants]
        for task_id in tasks:
            size = _split_size(task_id, "test")
            bad = [i for i in indices if i >= size]
            if bad:
                raise BadArgument(_flag(dest), f"index {bad[0]} is outside the test split of {task_id} "
                                                f"(0..{size - 1})")
    return check


def index_arg(dest: str, task_dest: str, split_dest: str) -> Check:
    """The index `dest` must be inside the split `split_dest` of the task `task_dest` (when one is given)."""
    def check(args: argparse.Namespace) -> None:
        task_id = getattr(args, task_dest)
        if task_id is None:
            return
        size = _split_size(task_id, getattr(args, split_dest))
        if getattr(args, dest) >= size:
            raise BadArgument(_flag(dest), f"index {getattr(args, dest)} is outside the {getattr(args, split_dest)} "
                                           f"split of {task_id} (0..{size - 1})")
    return check


def run_checks(args: argparse.Namespace) -> None:
    """Run the command's checks (`checks` of its parser's defaults), in order; the first bad one raises."""
    for check in getattr(args, "checks", None) or []:
        check(args)
