"""Speed benchmarks: run all with ``python -m benchmarks`` (or one: ``python -m benchmarks.bench_core``)."""
