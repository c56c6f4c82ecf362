"""Offline-RL algorithms that learn a policy from a set of a dataset's rows.

The lean torch versions of d3rlpy's BC (:mod:`.bc`), CRR (:mod:`.crr`), TD3+BC (:mod:`.td3bc`)
and IQL (:mod:`.iql`) on d3rlpy's default networks (:mod:`.networks`), the loop they share
(:mod:`.training`), d3rlpy itself as the reference backend (:mod:`.d3rlpy_backend`), one record
per algorithm (:mod:`.algorithms`), one interface over both backends that trains a set of rows
and evaluates the policy at checkpoints (:mod:`.policy`), transition batches (:mod:`.batches`)
and online evaluation with batched inference and fixed seeds (:mod:`.online`). What the
downstream campaign does with them is :mod:`mbbench.evaluation.downstream`.
"""
