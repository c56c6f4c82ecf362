"""Diagnostics: why the method chose its K (like the paper's figures 6 and 7).

With ``diagnostics=DIR`` the method writes ``DIR/trace.json`` (per cluster: remaining and seed
sizes, each round's threshold, membership and vote weights, and whether it was the last) and
``DIR/cluster-<k>.png``: the histogram of the last round's trajectory probabilities, the
density curve and the chosen threshold.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mbbench.atomic import write_json_atomic
from mbbench.figures import pyplot, save_figure


def write_diagnostics(folder: str | Path, clusters: list[dict[str, Any]]) -> None:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    trace = [{k: v for k, v in c.items() if k not in ("probabilities", "curve")}
             for c in clusters]
    write_json_atomic(folder / "trace.json", {"clusters": trace, "k": len(clusters)})
    for cluster in clusters:
        _plot(folder / f"cluster-{cluster['cluster']}.png", cluster)


def _plot(path: Path, cluster: dict[str, Any]) -> None:
    plt = pyplot()

    probs = np.asarray(cluster["probabilities"])
    grid, density = cluster["curve"]
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.hist(probs, bins=50, range=(0, 1), density=True, alpha=0.5, label="trajectories")
    ax.plot(grid, density, label="density")
    if cluster["threshold"] is not None:
        ax.axvline(cluster["threshold"], color="red", linestyle="--", label="threshold")
    verdict = "last cluster" if cluster["last"] else f"{cluster['lower_mode']} below"
    ax.set_title(f"cluster {cluster['cluster']}: {cluster['members']} members, {verdict}",
                 fontsize=9)
    ax.set_xlabel("trajectory probability")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
