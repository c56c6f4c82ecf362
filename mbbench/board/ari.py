"""The ARI section of the board: one ARI table per variant (datasets as rows, methods as
columns, mean ± std over seeds, domain and overall averages as in the paper's Table 1), the
estimated number of clusters, runtime and peak memory, the paper's published numbers beside
ours, and the ARI figure. Columns follow the method registry's order."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mbbench import paper_numbers
from mbbench.board.markdown import EMPTY, domain_of, domain_rank, domains, mean_std, table
from mbbench.errors import MbbenchError
from mbbench.evaluation.rows import ResultRow
from mbbench.figures import pyplot, save_figure
from mbbench.methods.registry import BUILTIN_METHODS, available_methods
from mbbench.tasks import VARIANTS

FIGURE_NAME = "ari.png"

PAPER_COLUMNS = (
    ("KM+a", "kmeans-actions", "mixed"),
    ("KM+(s,a,s',r)", "kmeans-transitions", "mixed"),
    ("KM+TAAT", "kmeans-taat", "mixed"),
    ("DBSCAN+TAAT", "dbscan-taat", "mixed"),
    ("paper's method", "behaviour-aware", "mixed"),
    ("imbalanced", "behaviour-aware", "imbalanced"),
    ("noisy", "behaviour-aware", "noisy"),
)


def _column_label(method: str, params: dict[str, Any], track: str) -> str:
    """The method's name, its non-default label-shaping hyperparameters and its track marks."""
    cls = available_methods().get(method)
    defaults = cls.param_defaults() if cls is not None else {}
    changed = {k: v for k, v in params.items() if defaults.get(k, object()) != v}
    label = method + (" (" + ", ".join(f"{k}={v}" for k, v in sorted(changed.items())) + ")"
                      if changed and cls is not None else "")
    if params.get("selection") == "oracle":
        label += " ‡"
    if track == "given-k":
        label += " †"
    return label


def _dataset_label(row: ResultRow) -> str:
    return f"{row.task} ({row.preset})" if row.task and row.preset else row.dataset


def _method_sort_key(column: tuple[str, str]) -> tuple:
    """Built-in methods in the registry's order, then everyone else's by name."""
    order = list(BUILTIN_METHODS)
    method = column[0]
    rank = order.index(method) if method in order else len(order)
    return (rank, method, column[1])


class Grid:
    """ARI (and other fields) grouped by variant, dataset and method column."""

    def __init__(self, rows: Iterable[ResultRow]):
        self.values: dict[tuple, list[ResultRow]] = defaultdict(list)
        self.failures: list[ResultRow] = []
        self.labels: dict[tuple[str, str], str] = {}
        self.domains: dict[str, str] = {}
        self.tasks: dict[str, tuple[str | None, str | None]] = {}
        for row in rows:
            column = row.column()
            self.labels.setdefault(column, _column_label(row.method, row.params, row.track))
            if not row.ok:
                self.failures.append(row)
                continue
            dataset = _dataset_label(row)
            self.domains[dataset] = domain_of(row.task)
            self.tasks[dataset] = (row.task, row.preset)
            self.values[(row.variant or "mixed", dataset, column)].append(row)

    def variants(self) -> list[str]:
        present = {key[0] for key in self.values}
        return [v for v in VARIANTS if v in present] + sorted(present - set(VARIANTS))

    def datasets(self, variant: str) -> list[str]:
        names = {key[1] for key in self.values if key[0] == variant}
        return sorted(names, key=lambda d: (domain_rank(self.domains[d]), d))

    def columns(self, variant: str | None = None) -> list[tuple[str, str]]:
        cols = {key[2] for key in self.values if variant is None or key[0] == variant}
        return sorted(cols, key=_method_sort_key)

    def field(self, variant: str, dataset: str, column: tuple, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.values.get((variant, dataset, column), [])
                         if getattr(r, name) is not None], dtype=np.float64)


def ari_table(grid: Grid, variant: str) -> list[str]:
    columns = grid.columns(variant)
    datasets = grid.datasets(variant)
    body = []
    means: dict[tuple, dict[str, float]] = defaultdict(dict)
    for dataset in datasets:
        cells = []
        for column in columns:
            ari = grid.field(variant, dataset, column, "ari")
            cells.append(mean_std(ari))
            if ari.size:
                means[column][dataset] = float(ari.mean())
        body.append([dataset] + cells)
    groups = [(d, [x for x in datasets if grid.domains[x] == d]) for d in domains()]
    groups = [(d, members) for d, members in groups if members]
    if len(datasets) > 1:
        for name, members in groups + [("overall", datasets)]:
            if len(members) < 2 and name != "overall":
                continue
            cells = []
            for column in columns:
                got = [means[column][d] for d in members if d in means[column]]
                mark = "" if len(got) == len(members) else f" ({len(got)}/{len(members)})"
                cells.append(f"**{np.mean(got):.3f}**{mark}" if got else EMPTY)
            body.append([f"**{name} average**"] + cells)
    return table(["dataset"] + [grid.labels[c] for c in columns], body)


def k_table(grid: Grid) -> list[str]:
    body = []
    for variant in grid.variants():
        columns = grid.columns(variant)
        for dataset in grid.datasets(variant):
            k_true = next((r.k_true for c in columns
                           for r in grid.values.get((variant, dataset, c), [])), "?")
            cells = [mean_std(grid.field(variant, dataset, c, "k_estimated"), 1)
                     for c in columns]
            body.append([f"{dataset} · {variant}", str(k_true)] + cells)
    columns = grid.columns()
    return table(["dataset · variant", "true K"] + [grid.labels[c] for c in columns], body)


def runtime_table(grid: Grid) -> list[str]:
    columns = grid.columns()
    body = []
    for variant in grid.variants():
        for dataset in grid.datasets(variant):
            cells = []
            for column in columns:
                t = grid.field(variant, dataset, column, "time_s")
                mem = grid.field(variant, dataset, column, "peak_memory_mb")
                cells.append(EMPTY if t.size == 0 else
                             f"{t.mean():.2f} s" + (f" / {mem.max():.0f} MB" if mem.size else ""))
            body.append([f"{dataset} · {variant}"] + cells)
    return table(["dataset · variant"] + [grid.labels[c] for c in columns], body)


def paper_table(grid: Grid) -> list[str]:
    body = []
    for task, paper in paper_numbers.TABLE1.items():
        cells = []
        for (_, method, variant), published in zip(PAPER_COLUMNS, paper, strict=True):
            ours = _ours(grid, task, method, variant)
            cells.append(f"{published:.3f} / {ours}")
        body.append([task] + cells)
    header = ["dataset"] + [label for label, _, _ in PAPER_COLUMNS]
    return table(header, body)


def _ours(grid: Grid, task: str, method: str, variant: str) -> str:
    """Our ARI for the task, from the preset nearest the paper's (paper > pair, TriFinger's
    two-behaviour layout > standard > smoke)."""
    for preset in ("paper", "pair", "standard", "smoke"):
        dataset = next((d for d, (t, p) in grid.tasks.items() if t == task and p == preset), None)
        if dataset is None:
            continue
        for column in grid.columns(variant):
            if column[0] == method and "oracle" not in grid.labels[column]:
                ari = grid.field(variant, dataset, column, "ari")
                if ari.size:
                    return f"{ari.mean():.3f}" + ("" if preset == "standard" else f" ({preset})")
    return EMPTY


FRESH_INTRO = ("The standard policies collected under other rollout seeds, another noise and "
               "fewer episodes per policy (`tasks.fresh_recipe`); no setting was chosen on these "
               "datasets. The same methods and settings as above.")
OTHER_BUILDS_INTRO = ("The board's datasets built from the zoo on a CPU whose torch kernels "
                      "give other bytes (their other builds, see Datasets above): the rows of "
                      "methods measured there, never averaged with the tables above. The "
                      "rebuild checks under Analyses compare the two builds method by method.")


def apart_section(title: str, intro: str, grid: Grid) -> list[str]:
    """ARI per variant and K for rows kept apart from the board's tables (the fresh-data suite,
    the other builds), beside them and never averaged with them."""
    lines = [f"## {title}", "", intro, ""]
    for variant in grid.variants():
        lines += [f"### ARI: {variant}", ""] + ari_table(grid, variant) + [""]
    return lines + ["### Estimated number of clusters", ""] + k_table(grid) + [""]


def render_figure(rows: Sequence[ResultRow], path: str | Path) -> Path:
    """Grouped bar chart of mean ARI per dataset and method, one panel per variant."""
    plt = pyplot()

    grid = Grid(rows)
    variants = grid.variants()
    if not variants:
        raise MbbenchError("no successful rows to plot")
    n_datasets = max(len(grid.datasets(v)) for v in variants)
    fig, axes = plt.subplots(len(variants), 1, squeeze=False,
                             figsize=(min(4 + 1.5 * n_datasets, 16), 2.6 * len(variants) + 0.8))
    for ax, variant in zip(axes[:, 0], variants, strict=True):
        datasets, columns = grid.datasets(variant), grid.columns(variant)
        width = 0.8 / max(len(columns), 1)
        for i, column in enumerate(columns):
            means = [grid.field(variant, d, column, "ari") for d in datasets]
            heights = [m.mean() if m.size else 0.0 for m in means]
            errors = [m.std() if m.size else 0.0 for m in means]
            ax.bar(np.arange(len(datasets)) + i * width, heights, width, yerr=errors,
                   label=grid.labels[column])
        ax.set_xticks(np.arange(len(datasets)) + 0.4 - width / 2, datasets, fontsize=8)
        ax.set_ylim(min(0.0, ax.get_ylim()[0]), 1.05)
        ax.set_ylabel("ARI")
        ax.set_title(f"variant: {variant}")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=4, loc="upper center")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_figheight()))
    return save_figure(fig, path)
