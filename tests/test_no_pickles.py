"""No pickles: none tracked, nothing in uavbench/ or benchmarks/ unpickles, and the README's outputs are ignored."""

from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _unsafe_loads(path: Path) -> list[str]:
    """The calls of `path` that unpickle: pickle.load(s), an Unpickler, torch.load without weights_only=True."""
    found = []
    where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Attribute) and node.attr == "Unpickler":
            found.append(f"{where}:{node.lineno} Unpickler")
        if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Attribute):
            continue
        owner = node.func.value.id if isinstance(node.func.value, ast.Name) else ""
        if owner in ("pickle", "cloudpickle", "dill") and node.func.attr in ("load", "loads"):
            found.append(f"{where}:{node.lineno} {owner}.{node.func.attr}")
        if owner == "torch" and node.func.attr == "load":
            safe = any(k.arg == "weights_only" and isinstance(k.value, ast.Constant) and k.value.value is True
                       for k in node.keywords)
            if not safe:
                found.append(f"{where}:{node.lineno} torch.load without weights_only=True")
    return found


def test_nothing_in_the_package_or_the_benchmarks_unpickles():
    files = sorted((ROOT / "uavbench").rglob("*.py")) + sorted((ROOT / "benchmarks").rglob("*.py"))
    assert files
    assert [hit for path in files for hit in _unsafe_loads(path)] == []


def test_the_check_sees_an_unsafe_load(tmp_path: Path):
    bad = tmp_path / "probe.py"
    bad.write_text("import pickle, torch\npickle.load(open('x', 'rb'))\ntorch.load('w.pt')\n"
                   "torch.load('w.pt', weights_only=True)\nclass U(pickle.Unpickler):\n    pass\n")
    assert len(_unsafe_loads(bad)) == 3


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_no_pickle_is_tracked_and_the_readme_outputs_are_ignored():
    tracked = subprocess.run(["git", "ls-files", "*.pkl", "*.pickle"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    assert tracked == []
    paths = ["ckpt/x", "render/x.gif", "trajectory.png", "out/x", "leaderboards/paper/curves/state/mldrl/x.json",
             "a.pkl"]
    ignored = subprocess.run(["git", "check-ignore", *paths], cwd=ROOT, capture_output=True, text=True).stdout.split()
    assert ignored == paths
