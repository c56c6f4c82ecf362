"""Downstream rows -> the leaderboard's downstream section and its two figures.

Table 7's layout, one table per (algorithm, clustering method): tasks as rows; Multi, Uni*,
Uni-offline and Oracle Uni* as columns (tier-scale scores, mean ± std over seeds), domain and
overall averages, and the paper's Table 7 averages beside ours. The figures: score against
gradient steps for Multi, Uni* and Oracle Uni* per task (the paper's Figure 3), and each
method's Uni* score against its ARI across datasets.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np

from mbbench.board.markdown import EMPTY, domain_of, domain_rank, domains, mean_std, table
from mbbench.errors import MbbenchError
from mbbench.evaluation.budgets import BUDGETS
from mbbench.evaluation.downstream import HEADLINES, ORACLE
from mbbench.evaluation.rows import ResultRow
from mbbench.evaluation.scores import curve_summary
from mbbench.figures import pyplot, save_figure
from mbbench.offline_rl.algorithms import ALGORITHMS

CURVES_FIGURE = "downstream-curves.png"
#: the standard budget's steps: where a longer budget's curves are read for the comparison
SHORT = BUDGETS["standard"]["steps"]
SCATTER_FIGURE = "downstream-vs-ari.png"
HEADLINE_NAMES = {"multi": "Multi", "uni_star": "Uni*", "uni_offline": "Uni-offline",
                  "oracle_uni_star": "Oracle Uni*"}


def _task_label(row: ResultRow) -> str:
    label = str(row.task)
    return label if row.variant in (None, "mixed") else f"{label} ({row.variant})"


def _label(algorithm: str) -> str:
    return ALGORITHMS[algorithm].label if algorithm in ALGORITHMS else algorithm


def budget_of(row: ResultRow) -> int:
    """The gradient steps every policy of a downstream row was trained for."""
    return int(row.training["steps"])


def _group(rows: Sequence[ResultRow], other_builds: Collection[str] = ()
           ) -> dict[tuple[str, str, int, bool], dict[str, list[ResultRow]]]:
    """{(algorithm, method, budget, on another build): {task label: its ok rows}}: rows of
    different budgets never share a table, so no cell or average mixes them, and rows
    measured on another build of the board's datasets (their sha256 in ``other_builds``) are
    apart from rows on the board's own versions."""
    groups: dict[tuple[str, str, int, bool], dict[str, list[ResultRow]]] = defaultdict(
        lambda: defaultdict(list))
    for row in rows:
        if row.ok:
            key = (row.training["algorithm"], row.method, budget_of(row),
                   row.dataset_sha256 in other_builds)
            groups[key][_task_label(row)].append(row)
    return groups


def _scores(rows: Sequence[ResultRow], headline: str) -> np.ndarray:
    return np.array([r.downstream[headline]["score"] for r in rows], dtype=np.float64)


def _order(key: tuple[str, str, int, bool]) -> tuple:
    algorithm, method, budget, on_other = key
    algorithms = list(ALGORITHMS)
    return (algorithms.index(algorithm) if algorithm in algorithms else len(algorithms),
            method == ORACLE, method, budget, on_other)


def downstream_section(rows: Sequence[ResultRow], other_builds: Collection[str] = ()
                       ) -> list[str]:
    """Markdown lines of the downstream section (empty when there are no ok rows).
    ``other_builds``: the sha256 of the other builds of the board's datasets (another CPU's
    bytes of the same recipe); rows on them get tables of their own."""
    groups = _group(rows, other_builds)
    if not groups:
        return []
    headers = ["task", *(HEADLINE_NAMES[h] for h in HEADLINES), "seeds"]
    lines = ["## Downstream: policies learned from the clusters", "",
             "Normalised score on each dataset's tier scale (0 = the tier floor, 1 = the best "
             "behaviour policy's evaluated return), mean ± std over seeds. Multi: the policy "
             "learned from the whole dataset. Uni*: the best cluster's policy by online "
             "evaluation (the paper's). Uni-offline: the cluster with the highest mean return "
             "in the data, chosen without online evaluation. Oracle Uni*: the best policy over "
             "the true behaviours. Each table holds rows of one training budget; no average "
             "mixes budgets. Below each table: the final score, the mean of the last three "
             "checkpoints and the best checkpoint of the Multi, Uni* and Oracle Uni* policies "
             "(mean over seeds), so a curve that swings at its end shows.", ""]
    lines += _budget_comparison(groups)
    for (algorithm, method, budget, on_other), tasks in sorted(
            groups.items(), key=lambda kv: _order(kv[0])):
        example = next(iter(tasks.values()))[0].training
        where = ", on other builds" if on_other else ""
        datasets = sorted({r.dataset for members in tasks.values() for r in members})
        lines += [f"### {_label(algorithm)} on the clusters of {method}, {budget:,} steps{where}",
                  "", f"{budget:,} gradient steps ({example['backend']} backend), "
                  f"{example['eval_episodes']} evaluation episodes per policy"
                  f"{_checkpoints(example)}. Datasets: "
                  + ", ".join(f"`{d}`" for d in datasets)
                  + (" (other builds of the board's versions, see Datasets above)"
                     if on_other else "") + ".", ""]
        body = []
        names = sorted(tasks, key=lambda t: (domain_rank(domain_of(t)), t))
        for task in names:
            body.append([task, *(_score_cell(tasks[task], h) for h in HEADLINES),
                         str(len(tasks[task]))])
        for domain in domains():
            members = [t for t in names if domain_of(t) == domain]
            if 1 < len(members) < len(names):  # a one-task domain's average is that task
                body.append([f"*{domain} average*", *(_mean_cell(tasks, members, h)
                                                      for h in HEADLINES), ""])
        body.append(["**average**", *(_mean_cell(tasks, names, h) for h in HEADLINES), ""])
        published = ALGORITHMS[algorithm].paper_table7 if algorithm in ALGORITHMS else None
        if published is not None:
            uni, multi = published
            body.append(["*paper, Table 7 average*", f"{multi:.3f}", f"{uni:.3f}", EMPTY, EMPTY,
                         ""])
        lines += table(headers, body) + ["", _verdict(tasks, names), ""]
        lines += _stability_table(tasks, names) + [""]
    return lines


def _checkpoints(training: dict) -> str:
    """Where the learning curve was measured, when the budget names its checkpoints."""
    explicit = training.get("checkpoint_steps")
    if not explicit:
        return ""
    return (", checkpoints at " + ", ".join(f"{s:,}" for s in explicit)
            + f" on {training['curve_episodes']} episodes each")


STABLE_HEADLINES = ("multi", "uni_star", "oracle_uni_star")


def _stability_table(tasks: dict[str, list[ResultRow]], names: Sequence[str]) -> list[str]:
    """Per task: final / last-3 mean / best checkpoint of the Multi, Uni* and Oracle Uni*
    policies, each the mean over seeds."""
    body = []
    for task in names:
        cells = []
        for headline in STABLE_HEADLINES:
            summaries = [curve_summary([p["score"] for p in r.downstream[headline]["curve"]])
                         for r in tasks[task]]
            cells.append(" / ".join(f"{np.mean([s[k] for s in summaries]):.3f}"
                                    for k in ("final", "last3", "best")))
        body.append([task, *cells])
    return table(["task", *(f"{HEADLINE_NAMES[h]}: final / last-3 / best"
                            for h in STABLE_HEADLINES)], body)


def _score_cell(rows: Sequence[ResultRow], headline: str) -> str:
    """mean ± std of the score, and the mean success rate where the env reports one
    (TriFinger: the cube held at the goal)."""
    cell = mean_std(_scores(rows, headline))
    success = [r.downstream[headline].get("success_rate") for r in rows]
    if success and all(s is not None for s in success):
        cell += f" ({100 * np.mean(success):.0f}% success)"
    return cell


def _mean_cell(tasks: dict[str, list[ResultRow]], names: Sequence[str], headline: str) -> str:
    """The average over tasks of each task's mean score; refused for rows of mixed budgets."""
    budgets = sorted({budget_of(r) for t in names for r in tasks[t]})
    if len(budgets) > 1:
        raise MbbenchError("an average over downstream rows of different budgets ("
                           + ", ".join(f"{b:,}" for b in budgets) + " steps) is not a score")
    means = [_scores(tasks[t], headline).mean() for t in names]
    return f"{np.mean(means):.3f}"


def _budget_comparison(groups: dict[tuple[str, str, int, bool], dict[str, list[ResultRow]]]
                       ) -> list[str]:
    """Does the verdict survive a longer budget? Per (algorithm, clustering) trained at more
    than one budget: Uni* - Multi at each budget, over the tasks that every budget has (one
    table row; no average over tasks that only some budgets have)."""
    budgets: dict[tuple[str, str], list[tuple[int, bool]]] = defaultdict(list)
    for algorithm, method, budget, on_other in groups:
        budgets[(algorithm, method)].append((budget, on_other))
    body = []
    for (algorithm, method), found in sorted(budgets.items(),
                                             key=lambda kv: _order((*kv[0], 0, False))):
        if len(found) < 2:
            continue
        found.sort()
        shared = set.intersection(*(set(groups[(algorithm, method, *b)]) for b in found))
        if not shared:
            continue
        names = sorted(shared, key=lambda t: (domain_rank(domain_of(t)), t))
        cells = []
        for budget, on_other in found:
            tasks = groups[(algorithm, method, budget, on_other)]
            where = " (other builds)" if on_other else ""
            early = [[_gap_at(r, SHORT) for r in tasks[t]] for t in names]
            if budget > SHORT and all(g is not None for task in early for g in task):
                cells.append(_gap_cell(f"{SHORT:,}{where}, same policies",
                                       [np.mean(task) for task in early]))
            cells.append(_gap_cell(f"{budget:,}{where}", _gains(tasks, names)))
        body.append([_label(algorithm), method, ", ".join(names), "; ".join(cells)])
    if not body:
        return []
    return ["### Does the verdict survive a longer budget?", "",
            "Uni* - Multi (mean over the tasks) at each budget an algorithm and clustering "
            f"were trained at, over the tasks every one of those budgets has. A longer "
            f"budget's policies also give it at their {SHORT:,}-step checkpoint (\"same "
            "policies\": the same datasets and checkpoint episodes, Uni* the best cluster "
            "there).", "",
            *table(["algorithm", "clusters of", "tasks", "Uni* - Multi by budget"], body), ""]


def _gap_cell(label: str, gains: Sequence[float]) -> str:
    return (f"{label}: {np.mean(gains):+.3f}, Uni* ahead on {sum(g > 0 for g in gains)}"
            f"/{len(gains)}")


def _gap_at(row: ResultRow, step: int) -> float | None:
    """Uni* - Multi of one row at the checkpoint ``step`` of its policies' curves (Uni*: the
    best cluster there), or None where a curve has no such checkpoint."""
    def score(entry: dict) -> float | None:
        return next((p["score"] for p in entry["curve"] if p["step"] == step), None)

    multi = score(row.downstream["multi"])
    clusters = [score(c) for c in row.downstream["clusters"]]
    if multi is None or not clusters or None in clusters:
        return None
    return max(clusters) - multi


def _gains(tasks: dict[str, list[ResultRow]], names: Sequence[str]) -> np.ndarray:
    """Per task: Uni* - Multi of its mean scores."""
    return np.array([_scores(tasks[t], "uni_star").mean() - _scores(tasks[t], "multi").mean()
                     for t in names])


def _verdict(tasks: dict[str, list[ResultRow]], names: Sequence[str]) -> str:
    """One sentence: on how many tasks Uni* beats Multi, and by how much on average."""
    gains = _gains(tasks, names)
    return (f"Uni* beats Multi on {int((gains > 0).sum())} of {len(names)} task(s), by "
            f"{gains.mean():+.3f} on average.")


def render_curves(rows: Sequence[ResultRow], path: str | Path) -> Path:
    """Score against gradient steps of Multi, Uni* and Oracle Uni* (mean over seeds), one
    panel per (algorithm, task), for the first clustering method (and budget) of each
    algorithm."""
    plt = pyplot()
    groups = _group(rows)
    chosen: dict[str, tuple[str, str, int, bool]] = {}
    for key in sorted(groups, key=_order):
        chosen.setdefault(key[0], key)
    if not chosen:
        raise MbbenchError("no successful downstream rows to plot")
    tasks = sorted({t for key in chosen.values() for t in groups[key]})
    fig, axes = plt.subplots(len(chosen), len(tasks), squeeze=False,
                             figsize=(2.8 * len(tasks) + 0.5, 2.4 * len(chosen) + 0.6))
    for i, (algorithm, key) in enumerate(chosen.items()):
        method = key[1]
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            for headline in ("multi", "uni_star", "oracle_uni_star"):
                curves = [r.downstream[headline]["curve"]
                          for r in groups[key].get(task, [])]
                if not curves:
                    continue
                steps = [p["step"] for p in curves[0]]
                mean = np.mean([[p["score"] for p in c] for c in curves], axis=0)
                ax.plot(steps, mean, marker=".", label=HEADLINE_NAMES[headline],
                        linestyle="--" if headline == "oracle_uni_star" else "-")
            ax.set_title(f"{task}: {_label(algorithm)} ({method})",
                         fontsize=8)
            ax.set_xlabel("gradient steps", fontsize=7)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("normalised score")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=3, loc="upper center")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.4 / fig.get_figheight()))
    return save_figure(fig, path)


def render_score_vs_ari(rows: Sequence[ResultRow], clustering: Sequence[ResultRow],
                        path: str | Path) -> Path:
    """Each clustering method's Uni* score against its ARI on the same dataset (means over
    seeds), one panel per algorithm."""
    plt = pyplot()
    ari: dict[tuple[str, str], list[float]] = defaultdict(list)
    for row in clustering:
        if row.ok and row.ari is not None:
            ari[(row.method, str(row.dataset_sha256))].append(row.ari)
    points: dict[str, dict[str, list[tuple[float, float]]]] = defaultdict(lambda: defaultdict(list))
    per_dataset: dict[tuple, list[float]] = defaultdict(list)
    for row in rows:
        if row.ok and row.method != ORACLE and (row.method, str(row.dataset_sha256)) in ari:
            per_dataset[(row.training["algorithm"], row.method, str(row.dataset_sha256))].append(
                row.downstream["uni_star"]["score"])
    for (algorithm, method, sha), scores in per_dataset.items():
        points[algorithm][method].append((float(np.mean(ari[(method, sha)])),
                                          float(np.mean(scores))))
    if not points:  # e.g. only oracle rows: say so on the figure the page links to
        fig, ax = plt.subplots(figsize=(4, 1.2))
        ax.axis("off")
        ax.text(0.5, 0.5, "no clustering method with both downstream and ARI rows",
                ha="center", va="center", fontsize=8)
        return save_figure(fig, path)
    fig, axes = plt.subplots(1, len(points), squeeze=False, figsize=(3.6 * len(points), 3.2))
    for ax, (algorithm, methods) in zip(axes[0], sorted(points.items()), strict=True):
        for method, xy in sorted(methods.items()):
            x, y = zip(*xy, strict=True)
            ax.scatter(x, y, label=method, s=18)
        ax.set_xlabel("ARI (mean over seeds)", fontsize=8)
        ax.set_title(_label(algorithm), fontsize=9)
    axes[0, 0].set_ylabel("Uni* score")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
