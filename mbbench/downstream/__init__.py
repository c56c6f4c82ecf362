"""Downstream offline policy learning on a dataset's clusters (the paper's appendix A and H).

Built so far: the lean torch behaviour cloning of d3rlpy's BC (:mod:`.bc`), transition batches
from any subset of a dataset's episodes (:mod:`.batches`) and online evaluation in the task's
own environment with batched inference and fixed seeds (:mod:`.online`). CRR, TD3+BC, IQL, the
d3rlpy backend, the `mbbench downstream` command and its leaderboard section are not built yet.
"""
