"""``mbbench analyze paper``: the analyses of :mod:`.paper` on many datasets, written as CSVs,
figures and a README with our Table 2 beside the paper's.

Layout of ``out`` (default ``leaderboard/analyses``): ``separation.csv`` (Table 2),
``observation1.csv`` + ``observation1.png`` (the ratio curves) + ``observation1-<task>.png``
(the 5% matrices), ``wlln.csv`` + ``wlln.png``, ``mcs.csv`` + ``mcs.png``, ``tsne-<task>.png``
(TAAT embedding by true label and by each method's stored labels, seed 0), ``README.md``.
Every CSV row ends with its ``task`` and ``dataset``, which ``--update`` needs to redo one task.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mbbench import catalog, paper_numbers
from mbbench.analyze import paper
from mbbench.atomic import write_text_atomic
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.features import taat
from mbbench.figures import pyplot, save_figure

SCORES = ("silhouette", "calinski_harabasz", "davies_bouldin")


TABLES = ("separation", "observation1", "wlln", "mcs")


def analyze_paper(datasets: Sequence[str], out: str | Path, results: Sequence[str | Path] = (),
                  per_behaviour: int = 5000, pair_actions: int = 2000, runs: int = 100,
                  z: int = 20_000, report: Callable[[str], None] = print,
                  options: str = "", update: bool = False) -> Path:
    """Run every analysis on every dataset; write the CSVs, figures and README to ``out``.

    With ``update`` the other tasks' rows already in ``out`` are kept, so one task whose
    dataset got a new version is redone alone (every dataset need not rebuild on one
    machine). The README names the command that remakes it all: the datasets of every row,
    then ``options`` (the rest of the command line)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    earlier = _earlier_tables(out) if update else None
    tables: dict[str, list[pd.DataFrame]] = {k: [] for k in TABLES}
    for dataset in datasets:
        data = catalog.load_dataset(dataset)
        name = _name(data)
        report(f"{name}: separation, Observation 1, WLLN, MCS success, t-SNE")
        tag = {"task": name, "dataset": dataset}
        tables["separation"].append(paper.separation(data, per_behaviour).assign(**tag))
        curve, matrix = paper.observation_1(data, pair_actions)
        tables["observation1"].append(curve.assign(**tag))
        _matrix_figure(matrix, out / f"observation1-{name}.png", name)
        tables["wlln"].append(paper.wlln(data).assign(**tag))
        tables["mcs"].append(paper.mcs_success(data, runs=runs, z=z).assign(**tag))
        _tsne_figure(data, _stored_labels(data, results), out / f"tsne-{name}.png", name)
    frames = {k: pd.concat(v, ignore_index=True) for k, v in tables.items()}
    if earlier is not None:
        redone = set(frames["separation"]["task"])
        frames = {k: pd.concat([earlier[k][~earlier[k]["task"].isin(redone)], frames[k]],
                               ignore_index=True).sort_values("task", kind="stable")
                  for k in TABLES}
    ids = ",".join(dict.fromkeys(frames["separation"].sort_values("task")["dataset"]))
    command = f"mbbench analyze paper --dataset {ids}{options}"
    for key, frame in frames.items():
        write_text_atomic(out / f"{key}.csv", frame.to_csv(index=False))
    _curves_figure(frames["observation1"], "percentile", "ratio",
                   "percentile of smallest distances kept (%)", "delta_same / delta_diff",
                   out / "observation1.png")
    _curves_figure(frames["wlln"], "window", "mean_distance", "window length L (steps)",
                   "mean distance to the behaviour's mean action", out / "wlln.png", log_x=True)
    _curves_figure(frames["mcs"], "g", "success_rate", "g (trajectories per subset)",
                   "share of searches finding one behaviour", out / "mcs.png")
    target = out / "README.md"
    write_text_atomic(target, _readme(frames, per_behaviour, pair_actions, runs, z, command))
    return target


def _earlier_tables(out: Path) -> dict[str, pd.DataFrame]:
    """The tables an earlier ``analyze paper`` wrote to ``out``, for ``update`` to extend."""
    frames = {}
    for key in TABLES:
        path = out / f"{key}.csv"
        if not path.is_file():
            raise MbbenchError(f"--update: {path} does not exist; run `mbbench analyze paper` "
                               "on every dataset first")
        frame = pd.read_csv(path)
        if not {"task", "dataset"} <= set(frame.columns):
            raise MbbenchError(f"--update: {path} has no task and dataset columns (written by "
                               "an older mbbench); run `mbbench analyze paper` on every dataset")
        frames[key] = frame
    return frames


def _name(data: Trajectories) -> str:
    meta = data.metadata
    variant = meta.get("variant")
    task = str(meta.get("task") or meta.get("id", "dataset"))
    return task if variant in (None, "mixed") else f"{task}-{variant}"


def _stored_labels(data: Trajectories, results: Sequence[str | Path]
                   ) -> dict[str, np.ndarray]:
    """Each method's seed-0 episode labels on this dataset, from the results stores: the
    latest row of each measurement only, since a rerun's labels replace the earlier row's
    sidecar, which then no longer matches it."""
    found: dict[str, np.ndarray] = {}
    for path in results:
        store = LabelStore(path)
        for row in latest_rows(ResultStore(path).read()):
            if (row.kind == "clustering" and row.ok and row.seed == 0
                    and row.dataset_sha256 == data.sha256() and store.has(row)
                    and row.label_level == "episode"):
                found[row.method] = store.load(row)
    return found


def _curves_figure(frame: pd.DataFrame, x: str, y: str, xlabel: str, ylabel: str,
                   path: Path, log_x: bool = False) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for task, part in frame.groupby("task", sort=True):
        ax.plot(part[x], part[y], marker=".", label=task)
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def _matrix_figure(matrix: pd.DataFrame, path: Path, name: str) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4, 3.5))
    image = ax.imshow(matrix.to_numpy(), cmap="viridis")
    for (i, j), value in np.ndenumerate(matrix.to_numpy()):
        ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=6, color="w")
    ax.set_xticks(range(len(matrix)), matrix.columns)
    ax.set_yticks(range(len(matrix)), matrix.index)
    ax.set_title(f"{name}: mean of the lowest 5% of action distances", fontsize=8)
    fig.colorbar(image, ax=ax)
    fig.tight_layout()
    save_figure(fig, path)


def _tsne_figure(data: Trajectories, labelled: dict[str, np.ndarray], path: Path,
                 name: str) -> None:
    from sklearn.manifold import TSNE

    plt = pyplot()
    points = TSNE(2, random_state=0, init="pca").fit_transform(taat(data))
    panels = {"true label": data.labels, **labelled}
    fig, axes = plt.subplots(1, len(panels), squeeze=False, figsize=(3 * len(panels), 3))
    for ax, (title, labels) in zip(axes[0], panels.items(), strict=True):
        ax.scatter(points[:, 0], points[:, 1], c=labels, s=3, cmap="tab10")
        ax.set_title(title, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{name}: t-SNE of the TAATs", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def _span(values: pd.Series) -> str:
    low, high = int(values.min()), int(values.max())
    return f"{low:,}" if low == high else f"{low:,}-{high:,}"


def _findings(frames: dict[str, pd.DataFrame]) -> dict[str, str]:
    """One sentence per analysis, computed from its table (so a rerun cannot leave a stale
    claim behind)."""
    wide = frames["separation"].pivot(index="task", columns="feature")
    n = len(wide)
    wins = {"silhouette": int((wide["silhouette"]["TAAT"] > wide["silhouette"]["action"]).sum()),
            "Davies-Bouldin": int((wide["davies_bouldin"]["TAAT"]
                                   < wide["davies_bouldin"]["action"]).sum()),
            "Calinski-Harabasz": int((wide["calinski_harabasz"]["TAAT"]
                                      > wide["calinski_harabasz"]["action"]).sum())}
    points = frames["separation"].pivot(index="task", columns="feature", values="points")
    actions, taats = points["action"], points["TAAT"]
    obs = frames["observation1"]
    low = obs[obs["percentile"] == obs["percentile"].min()].set_index("task")["ratio"]
    wlln = frames["wlln"].sort_values("window").groupby("task")["mean_distance"]
    fall = wlln.last() / wlln.first()
    mcs = frames["mcs"]
    safe = mcs[mcs["success_rate"] >= 0.9].groupby("task")["g"].max()
    return {
        "table2": (f"TAAT separates the behaviours better than single actions on silhouette in "
                   f"{wins['silhouette']} of {n} tasks and on Davies-Bouldin in "
                   f"{wins['Davies-Bouldin']} of {n}; on Calinski-Harabasz in "
                   f"{wins['Calinski-Harabasz']} of {n}, a score that grows with the number of "
                   f"points, which favours the {_span(actions)} sampled actions over the "
                   f"{_span(taats)} TAATs of a dataset."),
        "observation1": (f"At the lowest percentile the ratio is {low.min():.2f}-{low.max():.2f} "
                         f"(lowest: {low.idxmin()}, highest: {low.idxmax()}), below 1 on "
                         f"{int((low < 1).sum())} of {len(low)} tasks."),
        "wlln": (f"From one step to the longest window the distance falls to "
                 f"{fall.min():.0%}-{fall.max():.0%} of its one-step value "
                 f"({int((fall < 1).sum())} of {len(fall)} tasks fall)."),
        "mcs": ("The largest g at which at least 90% of the searches find one behaviour: "
                + ", ".join(f"{task} {int(g)}" for task, g in safe.items())
                + " (behaviour-aware searches with g = 6 and 50 times the subsets)."),
    }


def _readme(frames: dict[str, pd.DataFrame], per_behaviour: int, pair_actions: int,
            runs: int, z: int, command: str) -> str:
    separation = frames["separation"]
    findings = _findings(frames)
    lines = ["# The paper's analyses on our datasets", "",
             f"Made by `{command}` (see `mbbench/analyze/paper.py` for the definitions). The "
             "tables behind every figure are the CSVs beside this page.", "",
             "## Table 2: clustering trend of single actions and of TAAT", "",
             f"True labels scored on {per_behaviour:,} sampled actions per behaviour and on "
             "every trajectory's TAAT. Each cell: ours (paper's, where the task is in the "
             "paper). Higher silhouette and Calinski-Harabasz, lower Davies-Bouldin: clearer "
             "clusters.", "",
             "| task | silhouette TAAT | silhouette action | CH TAAT | CH action | DB TAAT | "
             "DB action |", "|---|---|---|---|---|---|---|"]
    for task, part in separation.groupby("task", sort=True):
        by_feature = part.set_index("feature")
        published = paper_numbers.TABLE2.get(task)
        cells = []
        for index, score in enumerate(SCORES):
            for column, feature in enumerate(("TAAT", "action")):
                ours = by_feature.loc[feature, score]
                theirs = f" ({published[index][column]:g})" if published else ""
                cells.append(f"{ours:.3f}{theirs}" if score != "calinski_harabasz"
                             else f"{ours:,.0f}{theirs}")
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    lines += ["", findings["table2"], "", "## Observation 1", "",
              f"Mean of the lowest p% of pairwise distances between {pair_actions:,} sampled "
              "actions per behaviour, within a behaviour (delta_same) over between two "
              "(delta_diff): below 1 at small p means each behaviour has its own dense region "
              "of the action space.", "", findings["observation1"], "",
              "![Observation 1](observation1.png)", "",
              "## TAAT and trajectory length (WLLN)", "",
              "Mean distance of the mean action of L consecutive steps to its behaviour's mean "
              "action.", "", findings["wlln"], "", "![WLLN](wlln.png)", "",
              "## Monte-Carlo search success against g", "",
              f"Share of {runs} searches (z = {z:,} subsets each; the method itself uses 10^6) "
              "whose most compact g-subset of TAATs holds one behaviour only.", "",
              findings["mcs"], "", "![MCS success](mcs.png)", "",
              "## TAAT embeddings", "",
              "`tsne-<task>.png`: a t-SNE of every trajectory's TAAT coloured by the true label "
              "and by each method's labels (seed 0, from the results stores).", ""]
    return "\n".join(lines)
