"""The paper's behaviour-aware deep clustering (section 5), one module per step:

1. features: TAAT and its variants, in :mod:`mbbench.features` (shared with the baselines)
2. :mod:`.seed_set`: Monte-Carlo search for the densest subset, then its g2 nearest TAATs
3. :mod:`.negatives` and :mod:`.pu_filter`: the positive-unlabelled filter
4. :mod:`.threshold` and :mod:`.filtering`: trajectory probabilities, adaptive threshold,
   semi-supervised rounds until the membership converges
5. :mod:`.last_cluster`: the stop rule

:mod:`.config` holds every hyperparameter, :mod:`.method` the loop and the registration,
:mod:`.diagnostics` the per-round figures and trace.
"""
