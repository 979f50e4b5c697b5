"""Training plumbing the learned references share, written once (none of it is an agent).

    gae.py              generalised advantage estimation over time-major (T, B) data: MLDRL's rollouts and
                        the native trainer's decisions (a semi-MDP discount per decision) alike
    targets.py          what an adapt (or pretrain) target holds: layout, parameters, K, task id, whether its
                        map is hidden ("discover"), the harness's envs of it, its key
    budgets.py          the env-step budget of a phase: checked, metered or not, summarised
    threads.py          `torch_threads`: torch's intra-op thread count for a block, then restored
    sampling.py         seeded sampling of discrete actions from logits (the learned agents' `act`)
    grid_conv.py        the geometry of the small conv stack over the grid observation (MLDRL and SB3)
    training_reward.py  the rewards trained on ("aoi_drop", eq. 14, ...) per step
    macro_reward.py     the same per cell action (sb3-maskppo)

Importing this package imports nothing; torch is imported by the modules that need it, when they run.
"""
