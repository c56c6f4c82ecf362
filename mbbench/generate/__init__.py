"""Dataset generation: train -> select tiers -> collect rollouts -> mix variants -> store.

The toy task (:mod:`mbbench.generate.toy`) builds labelled datasets in milliseconds for tests and
examples; :mod:`mbbench.generate.variants` turns a mixed dataset into the imbalanced and noisy
variants of the paper's robustness test.
"""
