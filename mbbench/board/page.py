"""Result rows -> the markdown leaderboard and its figure.

Tables: one ARI table per variant (datasets as rows, methods as columns, mean ± std over seeds,
domain and overall averages as in the paper's Table 1), the estimated number of clusters, the
runtime and peak memory, failures with their reasons, and the paper's published numbers beside
ours. Downstream rows (policies learned from the clusters) get their own section, built by
:mod:`mbbench.board.downstream`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

from mbbench.atomic import write_text_atomic
from mbbench.board.ari import (
    FIGURE_NAME,
    FRESH_INTRO,
    OTHER_BUILDS_INTRO,
    Grid,
    apart_section,
    ari_table,
    k_table,
    paper_table,
    render_figure,
    runtime_table,
)
from mbbench.board.downstream import (
    CURVES_FIGURE,
    SCATTER_FIGURE,
    downstream_section,
    render_curves,
    render_score_vs_ari,
)
from mbbench.board.markdown import table
from mbbench.errors import MbbenchError
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.evaluation.rows import ResultRow
from mbbench.generate.manifest import (
    current_entries,
    equivalent_shas,
    other_build_shas,
    read_manifest,
    split_version,
)
from mbbench.layout import ANALYSES_FOLDER
from mbbench.methods.registry import available_methods
from mbbench.tasks import TASKS

OLDER_DATASET = "older dataset version"
OLDER_METHOD = "older version of the method"


def split_stale(rows: Sequence[ResultRow], entries: dict[str, dict[str, Any]]
                ) -> tuple[list[ResultRow], list[ResultRow]]:
    """(current, stale): a row is stale when the manifest's current version of its dataset
    (same task, preset and variant) has other bytes than the ones it was measured on, or
    when an older version of its method made it (see :func:`stale_reason`). A row on another
    build of the current version's recipe (:func:`~mbbench.generate.manifest.other_build_shas`)
    is current: the board shows it in tables of its own (they measure each build itself)."""
    current, others = _current_shas(entries), other_build_shas(entries)
    fresh, stale = [], []
    for row in rows:
        (stale if stale_reason(row, current, others) else fresh).append(row)
    return fresh, stale


def _current_shas(entries: dict[str, dict[str, Any]]) -> dict[tuple, set[str]]:
    """(task, preset, variant) -> the sha256 of each dataset's current version in the manifest
    and of the equivalent builds published with it."""
    return {(e.get("task"), e.get("preset"), e.get("variant")): equivalent_shas(e)
            for e in current_entries(entries).values()}


def stale_reason(row: ResultRow, current: dict[tuple, str],
                 other_builds: Collection[str] = ()) -> str | None:
    """Why ``row`` is stale, or None. ``current``: (task, preset, variant) -> the current
    version's sha256 and its equivalent builds'; ``other_builds``: the sha256 of the other
    builds of the current versions' recipes, whose rows are current.
    A row of an older ``revision`` of its method, or one whose hyperparameters are not the
    names its method has now (a setting added or removed since), was made by an older version
    of the method, or trained on its clusters (a downstream row): the board cannot say what the
    current method would have measured, so the rows must be rerun (a downstream rerun reuses
    the stored policies of clusters that came out the same)."""
    shas = current.get((row.task, row.preset, row.variant))
    if shas is not None and row.dataset_sha256 not in shas | set(other_builds):
        return OLDER_DATASET
    cls = available_methods().get(row.method)
    if cls is not None and row.method_revision < cls.revision:
        return OLDER_METHOD
    if cls is not None:  # a downstream row records the params of the method it trained on
        names = set(cls.param_defaults()) - set(cls.runtime_params)
        if set(row.params) != names:
            return OLDER_METHOD
    return None


def _board_clustering(rows: Sequence[ResultRow], other_builds: Collection[str]
                      ) -> list[ResultRow]:
    """The clustering rows of the ARI tables: not the fresh suite's and not those on another
    build (each a section of its own: the board measures each version itself, and the rebuild
    checks compare the two builds)."""
    return [r for r in rows if r.kind == "clustering" and r.preset != "fresh"
            and r.dataset_sha256 not in other_builds]


def load_rows(paths: Sequence[str | Path]) -> list[ResultRow]:
    """Rows of every results file, the latest per measurement."""
    rows: list[ResultRow] = []
    for path in paths:
        if not Path(path).exists():
            raise MbbenchError(f"{path}: no such results file")
        rows.extend(ResultStore(path).read())
    return latest_rows(rows)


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
        version = split_version(dataset_id)[1]
        body.append([f"{entry.get('task')} ({entry.get('preset')})", f"v{version}", met,
                     in_data, _other_builds_of(entries, dataset_id)])
    return table(["task", "version", "tier bands met (selection)",
                   "tiers in the collected data", "other builds"], body)


def _task_notes(entries: dict[str, dict[str, Any]]) -> list[str]:
    """One bullet per built-in task with datasets on the board whose ``notes`` say what its
    data is and is not (TriFinger Lift: no behaviour lifts the cube), so that a reader of a
    score sees the caveat beside it rather than only in the dataset's metadata."""
    tasks = sorted({entry.get("task") for entry in current_entries(entries).values()} & set(TASKS))
    by_note: dict[str, list[str]] = defaultdict(list)
    for name in tasks:
        if TASKS[name].notes:
            by_note[TASKS[name].notes.rstrip(".")].append(name)
    return [f"- **{', '.join(names)}**: {note}." for note, names in by_note.items()]


def _other_builds_of(entries: dict[str, dict[str, Any]], dataset_id: str) -> str:
    """The other builds of a version's recipe (the one it was rebuilt from, its published
    rebuilds) and its equivalent builds, each with the torch kernel set that built it."""
    def kernels(build: dict[str, Any]) -> str:
        return (build.get("built_on") or {}).get("torch_cpu_capability", "?")

    def check(entry: dict[str, Any]) -> str:
        done = entry.get("board_check")
        if done is None:
            return ""
        return f"; board check: mean \\|ΔARI\\| {done['mean_abs_delta']:.3f}"

    entry = entries[dataset_id]
    origin = entry.get("rebuilt_from")
    adopted = ([f"rebuilt from v{split_version(origin)[1]} "
                f"({kernels(entries.get(origin, {}))}{check(entry)})"] if origin else [])
    rebuilds = [f"v{split_version(i)[1]} ({kernels(e)}{check(e)})"
                for i, e in sorted(entries.items()) if e.get("rebuild_of") == dataset_id]
    equivalent = [f"equivalent ({kernels(b)}, {b['sha256'][:8]})"
                  for b in entry.get("equivalent_builds", [])]
    return ", ".join(adopted + rebuilds + equivalent) or "—"


def _stale_table(stale: Sequence[ResultRow], manifest: dict[str, dict[str, Any]]) -> list[str]:
    current, others = _current_shas(manifest), other_build_shas(manifest)
    counts: dict[tuple[str, str], int] = defaultdict(int)
    for row in stale:
        reason = stale_reason(row, current, others)
        counts[(row.method if reason == OLDER_METHOD else row.dataset, str(reason))] += 1
    return table(["dataset or method", "why", "rows"],
                  [[name, why, str(n)] for (name, why), n in sorted(counts.items())])


def _analyses_section(analyses: Sequence[tuple[str, str]]) -> list[str]:
    """Links to the ``mbbench analyze`` outputs beside the board: (path relative to the
    page, what it shows)."""
    if not analyses:
        return []
    return (["## Analyses", "", "Made by `mbbench analyze paper|uni-vs-multi|robustness|budget` "
             "(each command is on its page and in docs/analyses.md).", ""]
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
    # the fresh-data suite is apart from the board: its own section, in no table above it
    fresh = [r for r in rows if r.kind == "clustering" and r.preset == "fresh"]
    others = other_build_shas(manifest or {})
    on_others = [r for r in rows if r.kind == "clustering" and r.dataset_sha256 in others]
    rows = _board_clustering(rows, others)
    if not rows:
        raise MbbenchError("no clustering result rows to build a leaderboard from")
    grid = Grid(rows)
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
                  "Current version of each dataset by preset (`zoo/datasets.json`), whether its "
                  "selection met the tier bands, and whether the tiers hold in the collected "
                  "data: every expert's mean collected return above every intermediate's, above "
                  "every weak's, by at least 5% of the tier scale (gaps: expert-intermediate, "
                  "intermediate-weak). Another build is the same recipe built on a CPU whose "
                  "torch kernels give other bytes (its torch CPU capability in brackets, '?' "
                  "where unrecorded): a published rebuild of the version, or the build it was "
                  "rebuilt from; the board measures the version itself.", ""]
        lines += _datasets_table(manifest) + [""]
        notes = _task_notes(manifest)
        if notes:
            lines += ["Task notes:", ""] + notes + [""]
    for variant in grid.variants():
        lines += [f"## ARI: {variant}", ""] + ari_table(grid, variant) + [""]
    if figure:
        lines += [f"![ARI per dataset and method]({figure})", ""]
    lines += ["## Estimated number of clusters", "",
              "Mean over seeds of the number of clusters each method returned.", ""]
    lines += k_table(grid) + [""]
    lines += ["## Runtime", "", "Wall time of `fit_predict` (mean over seeds) / peak extra "
              "resident memory (max over seeds). Rows measured before the peak was taken per "
              "run can read low (down to 0 MB): a worker's later runs reused heap its earlier "
              "runs had freed (CHANGELOG.md).", ""]
    lines += runtime_table(grid) + [""]
    lines += ["## Beside the paper (Table 1)", "",
              "Each cell: the paper's published ARI / ours (standard preset unless marked). "
              "Our datasets are regenerated with other policies (see `mbbench/tasks.py`), so "
              "the numbers compare methods, not datasets.", ""]
    lines += paper_table(grid) + [""]
    if fresh:
        lines += apart_section("Fresh-data suite", FRESH_INTRO, Grid(fresh))
    if on_others:
        lines += apart_section("On other builds", OTHER_BUILDS_INTRO, Grid(on_others))
    section = downstream_section(downstream, others)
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
        lines += table(["method", "dataset", "seed", "reason"], [
            [r.method, r.dataset, str(r.seed), str(r.error).replace("|", "\\|")]
            for r in grid.failures
        ]) + [""]
    return "\n".join(lines)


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
    found += [(path, title) for path, title in [
        (folder / "budget.md", "Budget ladder: Multi against every behaviour from 1k to 200k "
                               "gradient steps (table)"),
        *((p, f"Budget ladder: {p.stem.removeprefix('budget-')}")
          for p in sorted(folder.glob("budget-*.png")))]]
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
    board = _board_clustering(current, other_build_shas(entries))
    has_ok = any(r.ok for r in board)
    if has_ok:
        render_figure(board, out_dir / FIGURE_NAME)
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
