"""``mbbench analyze budget``: does the downstream verdict survive the budgets the field trusts?

The standard board trains every policy for a few thousand gradient steps; the field trains
500k-1M. The budget ladder trains, per dataset and algorithm, the policy of the whole dataset
(Multi) and of every true behaviour (the oracle's clusters) once, to a large budget, and
evaluates it at log-spaced checkpoints (:data:`~mbbench.evaluation.budgets.LADDER_STEPS`) on
:data:`~mbbench.evaluation.budgets.LADDER_EPISODES` episodes each, so one run gives the score
at every budget on the ladder. From the curves:

* the **plateau**: the first checkpoint whose score is within :data:`PLATEAU_TOLERANCE` (on the
  tier scale) of the best score at that checkpoint or any later one; a curve whose plateau is
  its last checkpoint is still climbing;
* **Uni\\* - Multi** at the standard budget (:data:`SHORT_BUDGET`) and at the largest, and
  whether its sign holds (Uni\\* is the best behaviour's policy at each checkpoint);
* **Kendall's tau** between the behaviours' order at the standard budget and at the largest;
* the **final**, **last-three-mean** and **best-checkpoint** scores (CORL reports final and
  best side by side; the mean of the last three damps a swinging curve).

Policies are the downstream campaign's (:class:`~mbbench.evaluation.downstream.PolicyJob`),
kept in ``<out>/budget.jsonl.policies/`` as each finishes, with trainer state saved at every
checkpoint and every :data:`~mbbench.offline_rl.policy.SAVE_EVERY` steps: an interrupted ladder
resumes each unfinished policy where it stopped and ends where an uninterrupted one would.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import kendalltau

from mbbench import catalog
from mbbench.atomic import write_text_atomic
from mbbench.errors import MbbenchError
from mbbench.evaluation.budgets import LADDER_EPISODES, LADDER_STEPS, ladder_spec
from mbbench.evaluation.downstream import PolicyJob, train_policy
from mbbench.evaluation.policies import PolicyStore, policy_key, rows_sha256
from mbbench.evaluation.scores import curve_summary, tier_scale
from mbbench.figures import pyplot, save_curve_panels
from mbbench.offline_rl.algorithms import ALGORITHMS, get_algorithm
from mbbench.parallel import Crashed, run_parallel

#: Largest budget per algorithm: 50k for every one, 200k for BC (cheap per step).
DEFAULT_STEPS = {"bc": 200_000, "crr": 50_000, "td3bc": 50_000, "iql": 50_000}
#: The standard board's budget, the ladder's short end.
SHORT_BUDGET = 5_000
#: A checkpoint within this much (tier scale) of the best later score is on the plateau.
PLATEAU_TOLERANCE = 0.05
#: Cheapest algorithm first, so whole (task, algorithm) groups land early in a long run.
_COST_ORDER = ("bc", "td3bc", "crr", "iql")


def parse_steps(text: str | None) -> dict[str, int]:
    """``"bc=200000,iql=50000"`` over :data:`DEFAULT_STEPS`."""
    steps = dict(DEFAULT_STEPS)
    for item in filter(None, (part.strip() for part in (text or "").split(","))):
        algorithm, _, value = item.partition("=")
        if algorithm not in ALGORITHMS or not value.isdigit():
            raise MbbenchError(f"--steps takes ALGO=N pairs with ALGO in {', '.join(ALGORITHMS)}, "
                               f"got {item!r}")
        steps[algorithm] = int(value)
    return steps


@dataclass(frozen=True)
class _Entry:
    """One policy of the ladder and what it stands for."""

    dataset: str
    task: str
    algorithm: str
    seed: int
    behaviour: str  # "multi" or the behaviour's label
    tier: str  # the behaviour's tier ("all" for multi)
    key: str


def _plan(datasets: Sequence[str], algorithms: Sequence[str], seeds: Sequence[int],
          steps: dict[str, int], episodes: int
          ) -> tuple[list[_Entry], dict[str, PolicyJob]]:
    entries, jobs = [], {}
    for dataset in datasets:
        data = catalog.load_dataset(dataset)
        if not data.has_labels:
            raise MbbenchError(f"{dataset}: the ladder needs ground-truth behaviour labels")
        task = str(data.metadata.get("task"))
        tiers = [str(p.get("tier")) for p in data.metadata.get("policies") or []]
        step_labels = data.broadcast(data.labels)
        sets = {"multi": np.arange(data.n_transitions)}
        sets |= {str(b): np.flatnonzero(step_labels == b) for b in np.unique(data.labels)}
        for algorithm in algorithms:
            spec = ladder_spec(algorithm, steps[algorithm], episodes)
            for seed in seeds:
                for behaviour, rows in sets.items():
                    key = policy_key(data.sha256(), rows_sha256(rows), spec.to_dict(), seed)
                    name = "Multi" if behaviour == "multi" else f"behaviour {behaviour}"
                    what = f"{algorithm} on {name} of {dataset}"
                    jobs.setdefault(key, PolicyJob(key, dataset, rows, spec, int(seed), what))
                    tier = "all" if behaviour == "multi" else (
                        tiers[int(behaviour)] if int(behaviour) < len(tiers) else "-")
                    entries.append(_Entry(dataset, task, algorithm, int(seed), behaviour,
                                          tier, key))
    return entries, jobs


def budget_ladder(datasets: Sequence[str], algorithms: Sequence[str], out: str | Path,
                  seeds: Sequence[int] = (0,), steps: dict[str, int] | None = None,
                  episodes: int = LADDER_EPISODES, workers: int = 1,
                  report: Callable[[str], None] = print, progress: bool = True,
                  command: str = "", train: bool = True) -> pd.DataFrame:
    """Train every ladder policy not yet in ``<out>/budget.jsonl.policies/`` (cheapest
    algorithm first), then write ``budget.csv``, ``budget.md`` and one figure per task from
    every finished policy; return the curves. A policy that fails is reported and left out;
    a rerun retries it. ``train=False`` only writes the outputs of the policies finished so
    far (a long ladder's progress, while it runs elsewhere)."""
    out = Path(out)
    steps = {**DEFAULT_STEPS, **(steps or {})}
    for algorithm in algorithms:
        get_algorithm(algorithm)  # an unknown one fails before any work
    store = PolicyStore(out / "budget.jsonl")
    entries, jobs = _plan(datasets, algorithms, seeds, steps, episodes)
    results = {k: store.get(k) for k in jobs}
    order = {a: i for i, a in enumerate(_COST_ORDER)}
    pending = sorted((store.resumable(job) for k, job in jobs.items()
                      if results[k] is None and train),
                     key=lambda j: (order.get(j.spec.algorithm, len(order)), j.seed))
    finished = sum(r is not None for r in results.values())
    report(f"training {len(pending)} ladder policies ({finished} of {len(jobs)} trained)")
    failures = []
    for result in run_parallel(train_policy, pending, workers=workers, progress=progress,
                               desc="budget ladder"):
        if isinstance(result, Crashed):
            result = {"key": result.job.key, "error": f"{result.job.what}: {result.reason}"}
        if "error" in result:
            failures.append(result["error"])
            report(f"failed: {result['error']}")
            continue
        store.put(result["key"], result)
        results[result["key"]] = result
        report(f"trained {jobs[result['key']].what} in {result['time_s']:.0f} s")
    frame = ladder_curves(entries, results)
    planned = {}
    for entry in entries:
        planned.setdefault((entry.task, entry.algorithm), set()).add(entry.behaviour)
    frame.attrs["planned"] = {k: len(v) for k, v in planned.items()}
    write_ladder(frame, out, command)
    if failures:
        report(f"{len(failures)} polic{'y' if len(failures) == 1 else 'ies'} failed; rerun "
               "the same command to retry them")
    return frame


def ladder_curves(entries: Sequence[_Entry], results: dict[str, dict | None]) -> pd.DataFrame:
    """One row per (finished policy, checkpoint), scores on the dataset's tier scale."""
    rows, scales = [], {}
    for entry in entries:
        result = results.get(entry.key)
        if result is None:
            continue
        if entry.dataset not in scales:
            scales[entry.dataset] = tier_scale(catalog.load_dataset(entry.dataset))
        for point in result["curve"]:
            rows.append({"dataset": entry.dataset, "task": entry.task,
                         "algorithm": entry.algorithm, "seed": entry.seed,
                         "behaviour": entry.behaviour, "tier": entry.tier,
                         "step": int(point["step"]), "return_mean": point["return_mean"],
                         "return_std": point["return_std"],
                         "success_rate": point.get("success_rate", np.nan),
                         "score": float(scales[entry.dataset].normalise(point["return_mean"]))})
    columns = ["dataset", "task", "algorithm", "seed", "behaviour", "tier", "step",
               "return_mean", "return_std", "success_rate", "score"]
    return pd.DataFrame(rows, columns=columns)


def plateau(steps: Sequence[int], scores: Sequence[float],
            tolerance: float = PLATEAU_TOLERANCE) -> int:
    """The first checkpoint whose score is within ``tolerance`` of the best score from there
    on: where more training no longer buys more than ``tolerance``."""
    scores = np.asarray(scores, dtype=np.float64)
    if scores.size == 0 or len(steps) != scores.size:
        raise MbbenchError("a plateau needs one score per checkpoint")
    best_from_here = np.maximum.accumulate(scores[::-1])[::-1]
    return int(steps[int(np.flatnonzero(scores >= best_from_here - tolerance)[0])])


def ladder_table(frame: pd.DataFrame, short: int | None = None,
                 planned: dict[tuple[str, str], int] | None = None) -> pd.DataFrame:
    """One row per (task, algorithm) whose Multi and behaviours are all finished: plateaus,
    Uni* - Multi at ``short`` and at the largest budget, whether its sign holds, Kendall's tau
    of the behaviours' order between the two, and Multi's and Uni*'s final / last-3 / best.
    ``short`` defaults to :data:`SHORT_BUDGET` (the last checkpoint at or below it is used);
    ``planned``: how many curves (Multi and the behaviours) each group has in all, so that a
    group with one still training is left out (default: the frame's ``attrs["planned"]``, which
    :func:`budget_ladder` sets)."""
    short = SHORT_BUDGET if short is None else short
    out = []
    for (task, algorithm), part in frame.groupby(["task", "algorithm"], sort=True):
        mean = part.groupby(["behaviour", "step"])["score"].mean().unstack("step")
        expected = (planned or frame.attrs.get("planned") or {}).get((task, algorithm), 3)
        if ("multi" not in mean.index or len(mean.index) < expected
                or mean.isna().any().any()):
            continue  # the group is not finished (or its policies' budgets differ)
        steps = [int(s) for s in mean.columns]
        multi = mean.loc["multi"].to_numpy()
        behaviours = mean.drop(index="multi")
        uni = behaviours.max(axis=0).to_numpy()
        largest = steps[-1]
        at = max([s for s in steps if s <= short], default=steps[0])
        tau = kendalltau(behaviours[at], behaviours[largest]).statistic
        gap_short = float(uni[steps.index(at)] - multi[steps.index(at)])
        gap_long = float(uni[-1] - multi[-1])
        out.append({
            "task": task, "algorithm": algorithm, "seeds": part["seed"].nunique(),
            "largest": largest, "multi_plateau": plateau(steps, multi),
            "uni_plateau": plateau(steps, uni), "gap_short": gap_short, "gap_long": gap_long,
            "sign_holds": bool(np.sign(gap_short) == np.sign(gap_long)),
            "tau": float(tau),
            **{f"multi_{k}": v for k, v in curve_summary(multi).items()},
            **{f"uni_{k}": v for k, v in curve_summary(uni).items()},
        })
    return pd.DataFrame(out)


def budget_needed(table: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm, over the tasks :func:`ladder_table` has finished: the budget by which
    every curve (Multi and Uni*, every task) is on its plateau, the latest of their plateaus,
    and the tasks where a curve is still climbing at the ladder's largest budget (there the
    budget is a lower bound). One budget per algorithm, not per task: the board trains every
    task alike."""
    rows = []
    for algorithm, part in table.groupby("algorithm", sort=True):
        latest = part[["multi_plateau", "uni_plateau"]].max(axis=1)
        climbing = (part["multi_plateau"] == part["largest"]) | (
            part["uni_plateau"] == part["largest"])
        rows.append({"algorithm": algorithm, "tasks": sorted(part["task"]),
                     "budget": int(latest.max()),
                     "climbing": sorted(part.loc[climbing, "task"])})
    return pd.DataFrame(rows, columns=["algorithm", "tasks", "budget", "climbing"])


def write_ladder(frame: pd.DataFrame, out: Path, command: str = "") -> None:
    """``budget.csv`` (every checkpoint), ``budget.md`` (the table of the finished groups) and
    ``budget-<task>.png``."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "budget.csv", frame.to_csv(index=False))
    table = ladder_table(frame)
    write_text_atomic(out / "budget.md", _page(table, frame, command))
    for task, part in frame.groupby("task"):
        _figure(part, out / f"budget-{task}.png", str(task))


def _page(table: pd.DataFrame, frame: pd.DataFrame, command: str) -> str:
    lines = ["# Budget ladder: Multi against the true behaviours, by training budget", "",
             f"Every policy evaluated on {LADDER_EPISODES} episodes at each checkpoint "
             f"({', '.join(f'{s:,}' for s in LADDER_STEPS[:8])}, ... up to its budget). "
             "Scores on the dataset's tier scale (0 = the tier floor, 1 = the best behaviour "
             f"policy). Plateau: the first checkpoint within {PLATEAU_TOLERANCE} of the best "
             "score from there on (the last checkpoint: still climbing). Uni*: the best "
             f"behaviour's policy at each checkpoint. tau: Kendall's tau between the "
             f"behaviours' order at {SHORT_BUDGET:,} steps and at the largest budget.", ""]
    if command:
        lines += ["Made by:", "", "```", command, "```", ""]
    if table.empty:
        lines.append("No (task, algorithm) has all its policies yet.")
    else:
        lines += ["| task | algorithm | seeds | largest | Multi plateau | Uni* plateau | "
                  f"Uni* - Multi at {SHORT_BUDGET:,} | at largest | sign holds | tau | "
                  "Multi final / last-3 / best | Uni* final / last-3 / best |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in table.itertuples():
            lines.append(
                f"| {r.task} | {r.algorithm} | {r.seeds} | {r.largest:,} | "
                f"{_steps(r.multi_plateau, r.largest)} | {_steps(r.uni_plateau, r.largest)} | "
                f"{r.gap_short:+.3f} | {r.gap_long:+.3f} | {'yes' if r.sign_holds else 'no'} | "
                f"{r.tau:+.2f} | {r.multi_final:.3f} / {r.multi_last3:.3f} / {r.multi_best:.3f}"
                f" | {r.uni_final:.3f} / {r.uni_last3:.3f} / {r.uni_best:.3f} |")
        lines += ["", "Budget each algorithm needs: the latest plateau of its Multi and Uni* "
                  "curves over the finished tasks (at least that, where one still climbs at "
                  "the largest budget).", "",
                  "| algorithm | tasks | every curve on its plateau by | still climbing |",
                  "|---|---|---|---|"]
        for r in budget_needed(table).itertuples():
            by = (f"{r.budget:,}" if not r.climbing else f">= {r.budget:,}")
            lines.append(f"| {r.algorithm} | {', '.join(r.tasks)} | {by} | "
                         f"{', '.join(r.climbing) or '-'} |")
    done = frame.groupby(["task", "algorithm"])["behaviour"].nunique()
    lines += ["", "Finished policies per (task, algorithm), seeds pooled: "
              + (", ".join(f"{t} {a} {n}" for (t, a), n in done.items()) or "none") + "."]
    return "\n".join(lines) + "\n"


def _steps(step: int, largest: int) -> str:
    return f"{step:,}" + (" (climbing)" if step == largest else "")


def _figure(frame: pd.DataFrame, path: Path, task: str) -> None:
    plt = pyplot()
    algorithms = [a for a in _COST_ORDER if a in set(frame["algorithm"])]
    fig, axes = plt.subplots(1, len(algorithms), squeeze=False,
                             figsize=(3.4 * len(algorithms), 3.0))
    for ax, algorithm in zip(axes[0], algorithms, strict=True):
        mean = (frame[frame["algorithm"] == algorithm]
                .groupby(["behaviour", "step"])["score"].mean().unstack("step"))
        for _, curve in mean.drop(index="multi", errors="ignore").iterrows():
            ax.plot(curve.index, curve.to_numpy(), color="0.7", linewidth=0.8)
        if len(mean.index.difference(["multi"])):
            uni = mean.drop(index="multi", errors="ignore").max(axis=0)
            ax.plot(uni.index, uni.to_numpy(), color="tab:green", marker=".", label="Uni*")
        if "multi" in mean.index:
            ax.plot(mean.columns, mean.loc["multi"].to_numpy(), color="tab:red", marker=".",
                    linestyle="--", label="Multi")
        ax.plot([], [], color="0.7", linewidth=0.8, label="each behaviour")
        ax.set_xscale("log")
        ax.set_title(f"{task}: {algorithm}", fontsize=8)
    save_curve_panels(fig, axes, path)
