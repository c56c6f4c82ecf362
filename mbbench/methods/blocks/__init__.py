"""Building blocks that several clustering methods share: single-thread K-means
(:mod:`.kmeans`), the batched ensemble network (:mod:`.networks`), per-cluster behaviour
policies (:mod:`.cluster_policies`), the state-support classifier (:mod:`.state_support`) and
the policy refinement with its settings (:mod:`.refinement`, :mod:`.refinement_config`)."""
