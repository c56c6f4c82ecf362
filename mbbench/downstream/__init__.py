"""Downstream offline policy learning on a dataset's clusters (the paper's appendix A and H).

The lean torch versions of d3rlpy's BC (:mod:`.bc`), CRR (:mod:`.crr`), TD3+BC (:mod:`.td3bc`)
and IQL (:mod:`.iql`) on d3rlpy's default networks (:mod:`.networks`), d3rlpy itself as the
reference backend (:mod:`.d3rlpy_backend`), one interface over both that trains a set of rows
and evaluates the policy at checkpoints (:mod:`.policy`), transition batches from any subset of
a dataset's rows (:mod:`.batches`), online evaluation in the task's own environment with batched
inference and fixed seeds (:mod:`.online`), a labelling's clusters as training sets with
Uni-offline's choice (:mod:`.clusters`), and the tier-scale normalised score (:mod:`.scores`).
The campaign (`mbbench downstream`) and its rows live in :mod:`mbbench.benchmark.downstream`,
the board's section in :mod:`mbbench.downstream_board`.
"""
