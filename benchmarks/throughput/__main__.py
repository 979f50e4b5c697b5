"""The runner: `python -m benchmarks.throughput [CASE ...] [--list] [--quick] [--out-dir DIR]`.

One case runs in this process, with its own options after its name (`CASE --help` lists them). Several
cases run one after the other, each in a fresh process with its defaults (or `--quick`), so that what
one case sets (pinning to a core, torch's thread count, compiled kernels) cannot change what the next one
measures, as when each was a script of its own.
"""

from __future__ import annotations

from benchmarks._common import emit_table  # sets the single-thread env first
from benchmarks.throughput import CASES, get_case

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _runner_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.throughput", add_help=False,
        description="Throughput measurements, each against its peer in the same run (benchmarks/README.md).",
        epilog="cases: " + ", ".join(CASES) + ". `--list` describes them; `CASE --help` gives a case's options.")
    parser.add_argument("cases", nargs="*", metavar="CASE", help="registered cases to run (default: all)")
    parser.add_argument("--list", action="store_true", help="list the registered cases and exit")
    parser.add_argument("--quick", action="store_true",
                        help="each case's small run (checks that it works; not the committed numbers)")
    parser.add_argument("--out-dir", type=Path, default=None,
                        help="also write each case's table to DIR/<its file> (benchmarks/results: the committed ones)")
    parser.add_argument("-h", "--help", action="store_true", help="this help, or with one CASE, the case's own")
    return parser


def _list() -> str:
    width = max(len(name) for name in CASES)
    return "\n".join(f"{case.name:<{width}}  {case.description} (-> {case.results})" for case in CASES.values())


def run_case(name: str, quick: bool, out_dir: Path | None, options: list[str]) -> None:
    """Run one case in this process: parse its options (quick ones first), measure, print and write its table."""
    case = get_case(name)
    args = case.parser().parse_args([*(case.quick if quick else ()), *options])
    table = case.load().run(args)
    emit_table(table, None if out_dir is None else out_dir / case.results)


def main(argv: list[str] | None = None) -> int:
    parser = _runner_parser()
    args, options = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    try:
        cases = [get_case(name).name for name in args.cases]
    except ValueError as err:
        parser.error(str(err))
    if args.help:
        print(get_case(cases[0]).parser().format_help() if len(cases) == 1 else parser.format_help())
        return 0
    if args.list:
        print(_list())
        return 0
    if options and len(cases) != 1:
        parser.error(f"a case's own options ({' '.join(options)}) go with exactly one CASE")
    if len(cases) == 1:
        run_case(cases[0], args.quick, args.out_dir, options)
        return 0
    failed = []
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))}
    for name in cases or list(CASES):
        command = [sys.executable, "-m", "benchmarks.throughput", name]
        command += ["--quick"] if args.quick else []
        command += ["--out-dir", str(args.out_dir.resolve())] if args.out_dir is not None else []
        print(f"## {name}: {get_case(name).description}", flush=True)
        if subprocess.run(command, cwd=ROOT, env=env).returncode != 0:
            failed.append(name)
        print(flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
