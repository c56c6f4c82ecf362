"""Dataset generation: train -> select tiers -> collect rollouts -> mix variants -> store.

The toy task (:mod:`mbbench.generate.toy`) builds labelled datasets in milliseconds for tests and
examples; :mod:`mbbench.generate.variants` turns a mixed dataset into the imbalanced and noisy
variants of the paper's robustness test.
"""

from mbbench.legacy_gym import import_quietly

import_quietly()  # before any stage imports stable-baselines3, which imports the old gym
