"""Where jobs run: the inline, local-pool and Ray executors, the worker process, progress bars and curves,
and `run_protocol`; also the shipped checkpoints' pre-training and the re-check of committed records.
Imports `protocol` and `results`; knows nothing of reports or submissions."""
