"""Building blocks that several clustering methods share: single-thread K-means
(:mod:`.kmeans`), the batched ensemble network (:mod:`.networks`) and per-cluster behaviour
policies (:mod:`.cluster_policies`)."""
