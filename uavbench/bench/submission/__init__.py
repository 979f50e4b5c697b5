"""Third-party agents: `submit` scores an agent kept in a sandbox and files it, `verify` re-runs it.

The agent runs in a sandboxed process of its own (bwrap or Landlock), spoken to over a channel by
the split protocol (`remote` here, `agent_server` there); the harness keeps the evaluations.
The top room: it composes `protocol`, `execution` and `report`.
"""
