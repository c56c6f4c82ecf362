"""The paper's published numbers (Hoang et al., ICML 2024), in one place: every board and analysis
that prints them beside ours reads them from here.
"""

from __future__ import annotations

#: The paper's Table 1 (ARI), columns: KM+a, KM+(s,a,s',r), KM+TAAT, DBSCAN+TAAT, ours,
#: ours on imbalanced, ours on noisy.
TABLE1 = {
    "ant": (0.086, 0.089, 0.866, 0.223, 0.971, 0.963, 0.971),
    "halfcheetah": (0.102, 0.104, 0.818, 0.143, 0.992, 0.985, 0.972),
    "hopper": (0.036, 0.034, 0.991, 0.502, 0.999, 1.000, 0.993),
    "walker2d": (0.067, 0.035, 0.964, 0.389, 0.993, 0.989, 0.965),
    "humanoid": (0.379, 0.298, 0.991, 0.286, 1.000, 0.976, 0.982),
    "hammer": (0.298, 0.215, 0.656, 0.001, 0.985, 0.988, 0.982),
    "door": (0.423, 0.475, 0.913, 0.019, 0.992, 0.989, 0.993),
    "pen": (0.274, 0.028, 0.519, 0.035, 0.984, 0.937, 0.969),
    # on the real robot's "mixed" data (one expert, one weaker policy); ours: the pair preset
    "trifinger-push": (0.213, 0.017, 0.508, 0.136, 0.996, 0.985, 0.978),
    "trifinger-lift": (0.117, 0.007, 0.301, 0.426, 0.961, 0.921, 0.941),
}
#: The paper's Table 2: task -> (silhouette, Calinski-Harabasz, Davies-Bouldin), each
#: (TAAT, single actions).
TABLE2 = {
    "ant": ((0.641, -0.011), (1802.917, 103.899), (0.602, 4.899)),
    "halfcheetah": ((0.733, -0.008), (8061.308, 59.783), (0.538, 14.586)),
    "hopper": ((0.730, -0.066), (51265.402, 136.884), (0.340, 9.651)),
    "walker2d": ((0.657, -0.021), (10002.706, 133.100), (0.567, 7.539)),
    "humanoid": ((0.656, 0.102), (8423.113, 301.105), (0.542, 3.441)),
    "hammer": ((0.130, 0.037), (1188.860, 139.607), (2.461, 4.100)),
    "door": ((0.399, 0.136), (4932.518, 333.985), (1.410, 3.281)),
    "pen": ((0.122, 0.049), (2371.950, 172.644), (2.641, 3.946)),
    "trifinger-push": ((0.214, 0.093), (953.260, 407.924), (1.883, 3.489)),
    "trifinger-lift": ((0.107, 0.041), (224.140, 188.734), (3.126, 4.899)),
}
#: The paper's Table 7 averages over its eight tasks: (Uni*, Multi), normalised scores.
TABLE7 = {"bc": (0.902, 0.627), "crr": (0.801, 0.530), "td3bc": (0.799, 0.635),
          "iql": (0.874, 0.669)}
