"""The long experiments: learning curves, reward studies, the reference table, tables rendered from records.

Each is a module run from the repository root: `python -m benchmarks.experiments.<name> --help`
(benchmarks/README.md lists them). Nothing here is a throughput case (those are `benchmarks.throughput`).
"""
