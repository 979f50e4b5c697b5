"""uavbench's measurements: `benchmarks.throughput` (one runner, registered cases) and `benchmarks.experiments`.

Kept empty on purpose: `benchmarks._common` must be imported before numpy, torch or numba (it sets their
thread counts), and nothing here may import those first. See benchmarks/README.md.
"""
