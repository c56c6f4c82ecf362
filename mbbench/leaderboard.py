"""Result rows -> the markdown leaderboard and its figure.

Tables: one ARI table per variant (datasets as rows, methods as columns, mean ± std over seeds,
domain and overall averages as in the paper's Table 1), the estimated number of clusters, the
runtime and peak memory, failures with their reasons, and the paper's published numbers beside
ours. Downstream rows (policies learned from the clusters) get their own section, built by
:mod:`mbbench.downstream_board`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mbbench.atomic import write_text_atomic
from mbbench.benchmark.results import ResultStore, latest_rows
from mbbench.benchmark.rows import ResultRow
from mbbench.downstream_board import (
    CURVES_FIGURE,
    SCATTER_FIGURE,
    downstream_section,
    render_curves,
    render_score_vs_ari,
)
from mbbench.errors import MbbenchError
from mbbench.figures import pyplot, save_figure
from mbbench.generate.manifest import current_entries, read_manifest
from mbbench.layout import ANALYSES_FOLDER
from mbbench.methods.registry import available_methods
from mbbench.tasks import TASKS, VARIANTS

METHOD_ORDER = ("kmeans-actions", "kmeans-transitions", "kmeans-taat", "pg-kmeans",
                "dbscan-taat", "gmm-bic-taat", "hdbscan-taat", "behaviour-aware",
                "behaviour-aware-refined")
DOMAIN_ORDER = ("locomotion", "hand", "toy", "other")
FIGURE_NAME = "ari.png"

#: The paper's Table 1 (ARI), columns: KM+a, KM+(s,a,s',r), KM+TAAT, DBSCAN+TAAT, ours,
#: ours on imbalanced, ours on noisy.
PAPER_TABLE1 = {
    "ant": (0.086, 0.089, 0.866, 0.223, 0.971, 0.963, 0.971),
    "halfcheetah": (0.102, 0.104, 0.818, 0.143, 0.992, 0.985, 0.972),
    "hopper": (0.036, 0.034, 0.991, 0.502, 0.999, 1.000, 0.993),
    "walker2d": (0.067, 0.035, 0.964, 0.389, 0.993, 0.989, 0.965),
    "humanoid": (0.379, 0.298, 0.991, 0.286, 1.000, 0.976, 0.982),
    "hammer": (0.298, 0.215, 0.656, 0.001, 0.985, 0.988, 0.982),
    "door": (0.423, 0.475, 0.913, 0.019, 0.992, 0.989, 0.993),
    "pen": (0.274, 0.028, 0.519, 0.035, 0.984, 0.937, 0.969),
}
PAPER_COLUMNS = (
    ("KM+a", "kmeans-actions", "mixed"),
    ("KM+(s,a,s',r)", "kmeans-transitions", "mixed"),
    ("KM+TAAT", "kmeans-taat", "mixed"),
    ("DBSCAN+TAAT", "dbscan-taat", "mixed"),
    ("paper's method", "behaviour-aware", "mixed"),
    ("imbalanced", "behaviour-aware", "imbalanced"),
    ("noisy", "behaviour-aware", "noisy"),
)


OLDER_DATASET = "older dataset version"
OLDER_METHOD = "older version of the method"


def split_stale(rows: Sequence[ResultRow], entries: dict[str, dict[str, Any]]
                ) -> tuple[list[ResultRow], list[ResultRow]]:
    """(current, stale): a row is stale when the manifest's current version of its dataset
    (same task, preset and variant) has other bytes than the ones it was measured on, or
    when an older version of its method made it (see :func:`stale_reason`)."""
    current = _current_shas(entries)
    fresh, stale = [], []
    for row in rows:
        (stale if stale_reason(row, current) else fresh).append(row)
    return fresh, stale


def _current_shas(entries: dict[str, dict[str, Any]]) -> dict[tuple, str]:
    """(task, preset, variant) -> sha256 of each dataset's current version in the manifest."""
    return {(e.get("task"), e.get("preset"), e.get("variant")): e["sha256"]
            for e in current_entries(entries).values()}


def stale_reason(row: ResultRow, current: dict[tuple, str]) -> str | None:
    """Why ``row`` is stale, or None. ``current``: (task, preset, variant) -> current sha256.
    A clustering row whose hyperparameters are not the names its method has now was made by
    an older version of it (a setting added or removed since): the board cannot say which
    setting of the current method it measured, so the rows must be rerun."""
    sha = current.get((row.task, row.preset, row.variant))
    if sha is not None and sha != row.dataset_sha256:
        return OLDER_DATASET
    cls = available_methods().get(row.method)
    if row.kind == "clustering" and cls is not None:
        names = set(cls.param_defaults()) - set(cls.runtime_params)
        if set(row.params) != names:
            return OLDER_METHOD
    return None


def load_rows(paths: Sequence[str | Path]) -> list[ResultRow]:
    """Rows of every results file, the latest per measurement."""
    rows: list[ResultRow] = []
    for path in paths:
        if not Path(path).exists():
            raise MbbenchError(f"{path}: no such results file")
        rows.extend(ResultStore(path).read())
    return latest_rows(rows)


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


def _domain(row: ResultRow) -> str:
    task = TASKS.get(str(row.task))
    return task.domain if task is not None else "other"


def _method_sort_key(column: tuple[str, str]) -> tuple:
    method = column[0]
    rank = METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER)
    return (rank, method, column[1])


class _Grid:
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
            self.domains[dataset] = _domain(row)
            self.tasks[dataset] = (row.task, row.preset)
            self.values[(row.variant or "mixed", dataset, column)].append(row)

    def variants(self) -> list[str]:
        present = {key[0] for key in self.values}
        return [v for v in VARIANTS if v in present] + sorted(present - set(VARIANTS))

    def datasets(self, variant: str) -> list[str]:
        names = {key[1] for key in self.values if key[0] == variant}
        return sorted(names, key=lambda d: (DOMAIN_ORDER.index(self.domains[d]), d))

    def columns(self, variant: str | None = None) -> list[tuple[str, str]]:
        cols = {key[2] for key in self.values if variant is None or key[0] == variant}
        return sorted(cols, key=_method_sort_key)

    def field(self, variant: str, dataset: str, column: tuple, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.values.get((variant, dataset, column), [])
                         if getattr(r, name) is not None], dtype=np.float64)


def _mean_std(values: np.ndarray, digits: int = 3) -> str:
    if values.size == 0:
        return "—"
    if values.size == 1:
        return f"{values[0]:.{digits}f}"
    return f"{values.mean():.{digits}f} ± {values.std(ddof=0):.{digits}f}"


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return lines


def _ari_table(grid: _Grid, variant: str) -> list[str]:
    columns = grid.columns(variant)
    datasets = grid.datasets(variant)
    body = []
    means: dict[tuple, dict[str, float]] = defaultdict(dict)
    for dataset in datasets:
        cells = []
        for column in columns:
            ari = grid.field(variant, dataset, column, "ari")
            cells.append(_mean_std(ari))
            if ari.size:
                means[column][dataset] = float(ari.mean())
        body.append([dataset] + cells)
    groups = [(d, [x for x in datasets if grid.domains[x] == d]) for d in DOMAIN_ORDER]
    groups = [(d, members) for d, members in groups if members]
    if len(datasets) > 1:
        for name, members in groups + [("overall", datasets)]:
            if len(members) < 2 and name != "overall":
                continue
            cells = []
            for column in columns:
                got = [means[column][d] for d in members if d in means[column]]
                mark = "" if len(got) == len(members) else f" ({len(got)}/{len(members)})"
                cells.append(f"**{np.mean(got):.3f}**{mark}" if got else "—")
            body.append([f"**{name} average**"] + cells)
    return _table(["dataset"] + [grid.labels[c] for c in columns], body)


def _k_table(grid: _Grid) -> list[str]:
    body = []
    for variant in grid.variants():
        columns = grid.columns(variant)
        for dataset in grid.datasets(variant):
            k_true = next((r.k_true for c in columns
                           for r in grid.values.get((variant, dataset, c), [])), "?")
            cells = [_mean_std(grid.field(variant, dataset, c, "k_estimated"), 1)
                     for c in columns]
            body.append([f"{dataset} · {variant}", str(k_true)] + cells)
    columns = grid.columns()
    return _table(["dataset · variant", "true K"] + [grid.labels[c] for c in columns], body)


def _runtime_table(grid: _Grid) -> list[str]:
    columns = grid.columns()
    body = []
    for variant in grid.variants():
        for dataset in grid.datasets(variant):
            cells = []
            for column in columns:
                t = grid.field(variant, dataset, column, "time_s")
                mem = grid.field(variant, dataset, column, "peak_memory_mb")
                cells.append("—" if t.size == 0 else
                             f"{t.mean():.2f} s" + (f" / {mem.max():.0f} MB" if mem.size else ""))
            body.append([f"{dataset} · {variant}"] + cells)
    return _table(["dataset · variant"] + [grid.labels[c] for c in columns], body)


def _paper_table(grid: _Grid) -> list[str]:
    body = []
    for task, paper in PAPER_TABLE1.items():
        cells = []
        for (_, method, variant), published in zip(PAPER_COLUMNS, paper, strict=True):
            ours = _ours(grid, task, method, variant)
            cells.append(f"{published:.3f} / {ours}")
        body.append([task] + cells)
    header = ["dataset"] + [label for label, _, _ in PAPER_COLUMNS]
    return _table(header, body)


def _ours(grid: _Grid, task: str, method: str, variant: str) -> str:
    """Our ARI for the task, from the biggest preset we have (paper > standard > smoke)."""
    for preset in ("paper", "standard", "smoke"):
        dataset = next((d for d, (t, p) in grid.tasks.items() if t == task and p == preset), None)
        if dataset is None:
            continue
        for column in grid.columns(variant):
            if column[0] == method and "oracle" not in grid.labels[column]:
                ari = grid.field(variant, dataset, column, "ari")
                if ari.size:
                    return f"{ari.mean():.3f}" + ("" if preset == "standard" else f" ({preset})")
    return "—"


def _datasets_table(entries: dict[str, dict[str, Any]]) -> list[str]:
    """Per task and preset: the current dataset version and whether its tiers hold."""
    body = []
    for dataset_id, entry in sorted(current_entries(entries).items()):
        if entry.get("variant") != "mixed":
            continue
        held = entry.get("collected_tiers")
        if held is None:
            in_data = "not recorded"
        else:
            gaps = ", ".join(f"{g:+.3f}" for g in held["gaps"])
            verdict = ("hold, clearly apart" if held["apart"] else
                       "ordered, **not clearly apart**" if held["ordered"] else "**do not hold**")
            in_data = f"{verdict} (gaps {gaps})"
        met = {True: "yes", False: "**missed** (see zoo/README.md)", None: "—"}[
            entry.get("tiers_met")]
        version = dataset_id.rsplit("-v", 1)[1]
        body.append([f"{entry.get('task')} ({entry.get('preset')})", f"v{version}", met,
                     in_data, _rebuilds_of(entries, dataset_id)])
    return _table(["task", "version", "tier bands met (selection)",
                   "tiers in the collected data", "rebuilds on other CPUs"], body)


def _rebuilds_of(entries: dict[str, dict[str, Any]], dataset_id: str) -> str:
    """The published rebuilds of a version, each with the torch kernel set that built it."""
    return ", ".join(
        f"v{i.rsplit('-v', 1)[1]} ({e.get('built_on', {}).get('torch_cpu_capability', '?')})"
        for i, e in sorted(entries.items()) if e.get("rebuild_of") == dataset_id) or "—"


def _stale_table(stale: Sequence[ResultRow], manifest: dict[str, dict[str, Any]]) -> list[str]:
    current = _current_shas(manifest)
    counts: dict[tuple[str, str], int] = defaultdict(int)
    for row in stale:
        reason = stale_reason(row, current)
        counts[(row.dataset if reason == OLDER_DATASET else row.method, str(reason))] += 1
    return _table(["dataset or method", "why", "rows"],
                  [[name, why, str(n)] for (name, why), n in sorted(counts.items())])


def _analyses_section(analyses: Sequence[tuple[str, str]]) -> list[str]:
    """Links to the ``mbbench analyze`` outputs beside the board: (path relative to the
    page, what it shows)."""
    if not analyses:
        return []
    return (["## Analyses", "", "Made by `mbbench analyze paper|uni-vs-multi|robustness` (each "
             "command is on its page and in the README's Analyses section).", ""]
            + [f"* [{title}]({path})" for path, title in analyses] + [""])


def render_markdown(rows: Sequence[ResultRow], figure: str | None = FIGURE_NAME,
                    sources: Sequence[str] = (), note: str | None = None,
                    manifest: dict[str, dict[str, Any]] | None = None,
                    analyses: Sequence[tuple[str, str]] = ()) -> str:
    """The leaderboard page for ``rows`` (use :func:`latest_rows` first). With the datasets
    ``manifest``, rows measured on an older version of a dataset are listed as stale and kept
    out of every table and average, and the page opens with each dataset's tier status.
    ``analyses``: (path relative to the page, title) of the analysis outputs to link."""
    rows, stale = split_stale(rows, manifest or {})
    downstream = [r for r in rows if r.kind == "downstream"]
    rows = [r for r in rows if r.kind == "clustering"]
    if not rows:
        raise MbbenchError("no clustering result rows to build a leaderboard from")
    grid = _Grid(rows)
    seeds = sorted({r.seed for r in rows})
    lines = [
        "# mbbench leaderboard",
        "",
        f"Built from {len(rows)} result rows"
        + (f" ({', '.join(sources)})" if sources else "")
        + f"; {len(seeds)} seed(s) per (method, dataset).",
        "",
        "Score: **ARI over transitions** (episode labels broadcast to their steps), mean ± std "
        "over seeds. † = *given K* track: the method was told the true number of behaviours. "
        "‡ = oracle: hyperparameters chosen with the ground-truth labels. Methods without a "
        "mark estimate K themselves. One hyperparameter setting per method for all datasets.",
        "",
    ]
    if note:
        lines += [f"> {note}", ""]
    if manifest:
        lines += ["## Datasets", "",
                  "Current version of each standard dataset (`zoo/datasets.json`), whether its "
                  "selection met the tier bands, and whether the tiers hold in the collected "
                  "data: every expert's mean collected return above every intermediate's, above "
                  "every weak's, by at least 5% of the tier scale (gaps: expert-intermediate, "
                  "intermediate-weak). A rebuild is the same recipe built on a CPU whose torch "
                  "kernels give other bytes (its torch CPU capability in brackets); the board "
                  "measures the version itself.", ""] + _datasets_table(manifest) + [""]
    for variant in grid.variants():
        lines += [f"## ARI: {variant}", ""] + _ari_table(grid, variant) + [""]
    if figure:
        lines += [f"![ARI per dataset and method]({figure})", ""]
    lines += ["## Estimated number of clusters", "",
              "Mean over seeds of the number of clusters each method returned.", ""]
    lines += _k_table(grid) + [""]
    lines += ["## Runtime", "", "Wall time of `fit_predict` (mean over seeds) / peak extra "
              "resident memory (max over seeds). Rows measured before mbbench's commit "
              "b64f3c4 can read low (down to 0 MB): a worker's later runs reused heap its "
              "earlier runs had freed, and their resident size never rose.", ""]
    lines += _runtime_table(grid) + [""]
    lines += ["## Beside the paper (Table 1)", "",
              "Each cell: the paper's published ARI / ours (standard preset unless marked). "
              "Our datasets are regenerated with other policies (see `mbbench/tasks.py`), so "
              "the numbers compare methods, not datasets.", ""]
    lines += _paper_table(grid) + [""]
    section = downstream_section(downstream)
    if section:
        lines += section
        if figure:
            lines += [f"![Score against gradient steps]({CURVES_FIGURE})", "",
                      f"![Uni* score against ARI]({SCATTER_FIGURE})", ""]
    lines += _analyses_section(analyses)
    if stale:
        lines += ["## Stale rows", "",
                  f"{len(stale)} rows were measured on an older version of their dataset or "
                  "made by an older version of their method; they are in no table or average "
                  "above. Rerun them with the current versions.", ""]
        lines += _stale_table(stale, manifest or {}) + [""]
    if grid.failures:
        lines += ["## Failed runs", ""]
        lines += _table(["method", "dataset", "seed", "reason"], [
            [r.method, r.dataset, str(r.seed), str(r.error).replace("|", "\\|")]
            for r in grid.failures
        ]) + [""]
    return "\n".join(lines)


def render_figure(rows: Sequence[ResultRow], path: str | Path) -> Path:
    """Grouped bar chart of mean ARI per dataset and method, one panel per variant."""
    plt = pyplot()

    grid = _Grid(rows)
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


def _analysis_files(out_dir: Path) -> list[tuple[str, str]]:
    """(path relative to the board, title) of the analysis outputs under ``out_dir/analyses``
    worth a link: the paper analyses' page, the uni-vs-multi and robustness figures, and the
    checks of the board on a rebuild of a dataset (``rebuild-check-<task>.md``)."""
    folder = out_dir / ANALYSES_FOLDER
    found = [(folder / "README.md", "The paper's analyses on our datasets (Table 2 beside the "
                                    "paper's, Observation 1, WLLN, MCS success against g, "
                                    "t-SNE)")]
    found += [(path, f"Uni vs multi (appendix A): {path.stem.removeprefix('uni-vs-multi-')}")
              for path in sorted(folder.glob("uni-vs-multi-*.png"))]
    found += [(path, f"Robustness: {path.stem.removeprefix('robustness-')}")
              for path in sorted(folder.glob("robustness-*.png"))]
    found += [(path, f"Rebuild check: {path.stem.removeprefix('rebuild-check-')} (the board on "
                     "a rebuild of its datasets with other bytes)")
              for path in sorted(folder.glob("rebuild-check-*.md"))]
    return [(path.relative_to(out_dir).as_posix(), title) for path, title in found
            if path.is_file()]


def publish(results: Sequence[str | Path], out_dir: str | Path, note: str | None = None,
            manifest_path: str | Path | None = None) -> Path:
    """Write ``out_dir/README.md`` and its figure from the given results files (rows on an
    older dataset version than ``manifest_path`` records are listed as stale)."""
    entries = read_manifest(manifest_path) if manifest_path is not None else {}
    rows = load_rows(results)
    out_dir = Path(out_dir)
    current, _ = split_stale(rows, entries)
    has_ok = any(r.ok and r.kind == "clustering" for r in current)
    if has_ok:
        render_figure([r for r in current if r.kind == "clustering"], out_dir / FIGURE_NAME)
        downstream = [r for r in current if r.kind == "downstream" and r.ok]
        if downstream:
            render_curves(downstream, out_dir / CURVES_FIGURE)
            render_score_vs_ari(downstream, current, out_dir / SCATTER_FIGURE)
    text = render_markdown(rows, FIGURE_NAME if has_ok else None,
                           sources=[Path(p).name for p in results], note=note,
                           manifest=entries, analyses=_analysis_files(out_dir))
    target = out_dir / "README.md"
    write_text_atomic(target, text + "\n")
    return target
