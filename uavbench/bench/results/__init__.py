"""What a run leaves behind: the run record, its provenance, the SQLite store, the statistics over records,
and the submissions ledger. The lowest room of the harness: it imports nothing of the others."""
