"""The test-split manifest: sha256 of every test task's before and after layout.

`uavbench/tasks/test_manifest.json` ships with the package. It pins the test tasks: a change
of NumPy's random streams, of a generator or of a family file that would silently change a
test layout makes `check_manifest()` (and the test suite) fail. It also records a hash of each
variant's spec (its fields except description and source, with the SystemParams *overrides*
rather than all of SystemParams), so a score-relevant edit to a family file without a
version bump is caught too.

    python -m uavbench.tasks.manifest            # check the shipped manifest (exit 1 on drift)
    python -m uavbench.tasks.manifest --write    # regenerate it

`--write` refuses to change the entry of an id that is already in the manifest: such a change
alters the tasks behind an existing id, so bump the family's version instead (new ids), or
pass `--force` if you really mean to (e.g. an id that was never released).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from importlib import resources
from pathlib import Path
from typing import Any, Sequence

from .registry import Registry, default_registry
from .types import HASH_DECIMALS, TaskSpec

__all__ = [
    "MANIFEST_NAME", "build_manifest", "check_manifest", "load_manifest", "main", "spec_sha256", "write_manifest",
]

MANIFEST_NAME = "test_manifest.json"
FORMAT = 1


def spec_sha256(spec: TaskSpec) -> str:
    """sha256 of the score-relevant fields of a variant (SystemParams by its overrides only)."""
    fields = spec.score_relevant_dict()
    del fields["params"]
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode("utf-8")).hexdigest()


def build_manifest(registry: Registry | None = None) -> dict[str, Any]:
    """Regenerate every test task of `registry` (default: the shipped one) and hash it."""
    registry = registry or default_registry()
    tasks: dict[str, Any] = {}
    for task_id in registry.ids():
        spec = registry.spec(task_id)
        entries = []
        for index in range(spec.test_seeds.count):
            task = registry.make(task_id, "test", index)
            entries.append({
                "index": index, "seed": task.seed,
                "before": task.layout_hash("before"), "after": task.layout_hash("after"),
            })
        tasks[task_id] = {"spec_sha256": spec_sha256(spec), "test": entries}
    return {
        "format": FORMAT,
        "hash": "sha256 of the float64 little-endian bytes of the (N, 2) layout in metres "
        f"rounded to {HASH_DECIMALS} decimals",
        "tasks": tasks,
    }


def load_manifest(path: str | Path | None = None) -> dict[str, Any]:
    """The manifest at `path`, or the one shipped in the package."""
    if path is None:
        text = resources.files("uavbench.tasks").joinpath(MANIFEST_NAME).read_text(encoding="utf-8")
    else:
        text = Path(path).read_text(encoding="utf-8")
    return json.loads(text)


def _compare(expected: dict[str, Any], actual: dict[str, Any], limit: int = 20) -> list[str]:
    problems: list[str] = []
    if expected.get("format") != actual.get("format"):
        problems.append(f"format {expected.get('format')!r} != {actual.get('format')!r}")
    old, new = expected.get("tasks", {}), actual["tasks"]
    problems += [f"{i}: registered but missing from the manifest" for i in new if i not in old]
    problems += [f"{i}: in the manifest but not registered" for i in old if i not in new]
    for task_id in (i for i in new if i in old):
        if old[task_id].get("spec_sha256") != new[task_id]["spec_sha256"]:
            problems.append(f"{task_id}: the variant's spec changed (bump the family's version)")
        before, after = old[task_id].get("test", []), new[task_id]["test"]
        if len(before) != len(after):
            problems.append(f"{task_id}: {len(before)} test tasks in the manifest, {len(after)} generated")
        for a, b in zip(before, after):
            for key in ("seed", "before", "after"):
                if a.get(key) != b[key]:
                    problems.append(f"{task_id} test index {b['index']}: {key} {a.get(key)} != {b[key]}")
    return problems[:limit] + ([f"... and {len(problems) - limit} more"] if len(problems) > limit else [])


def check_manifest(path: str | Path | None = None, registry: Registry | None = None) -> list[str]:
    """Differences between the manifest and the regenerated test tasks; empty when they agree."""
    return _compare(load_manifest(path), build_manifest(registry))


def write_manifest(path: str | Path | None = None, *, force: bool = False, registry: Registry | None = None) -> Path:
    """Regenerate the manifest into `path` (default: the package's source file) and return it.

    Entries of ids already in the manifest must not change unless `force` is true.
    """
    target = Path(path) if path is not None else Path(__file__).with_name(MANIFEST_NAME)
    fresh = build_manifest(registry)
    if target.exists() and not force:
        old = json.loads(target.read_text(encoding="utf-8"))
        still = {i: e for i, e in old.get("tasks", {}).items() if i in fresh["tasks"]}
        kept = {"format": old.get("format"), "tasks": still}
        changed = [p for p in _compare(kept, fresh) if "missing from the manifest" not in p]
        if changed:
            raise RuntimeError(
                "refusing to change the tasks of existing ids (bump the family's version, or pass --force):\n  "
                + "\n  ".join(changed)
            )
    target.write_text(json.dumps(fresh, indent=1) + "\n", encoding="utf-8")
    return target


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uavbench.tasks.manifest", description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="regenerate the manifest instead of checking it")
    parser.add_argument("--force", action="store_true", help="with --write: allow changing existing ids' entries")
    parser.add_argument("--path", type=Path, default=None, help="manifest file (default: the package's)")
    args = parser.parse_args(argv)
    if args.write:
        try:
            target = write_manifest(args.path, force=args.force)
        except RuntimeError as exc:
            print(exc, file=sys.stderr)
            return 1
        print(f"wrote {target}")
        return 0
    problems = check_manifest(args.path)
    for line in problems:
        print(line, file=sys.stderr)
    print("manifest OK" if not problems else f"manifest differs from the test tasks ({len(problems)} problem(s))")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
