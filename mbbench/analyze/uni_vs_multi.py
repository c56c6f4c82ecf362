"""``mbbench analyze uni-vs-multi``: the paper's appendix A on our data.

For every tier of a dataset (its two expert behaviours, its two intermediate ones, its two
weak ones), learning curves of an offline algorithm trained on each behaviour alone ("uni")
and on the two together ("multi"): does mixing two behaviours of the same quality already
hurt? The policies are the downstream campaign's (:mod:`mbbench.evaluation.downstream`): same
training spec, same online evaluation, kept in ``<out>/policies.jsonl.policies/`` so a rerun
or an interrupted run trains only what is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mbbench import catalog
from mbbench.atomic import write_text_atomic
from mbbench.errors import MbbenchError
from mbbench.evaluation.budgets import spec_for
from mbbench.evaluation.downstream import PolicyJob, train_policy
from mbbench.evaluation.policies import PolicyStore, policy_key, rows_sha256
from mbbench.evaluation.scores import tier_scale
from mbbench.figures import pyplot, save_curve_panels
from mbbench.parallel import Crashed, run_parallel


def tier_pairs(metadata: dict) -> dict[str, list[int]]:
    """{tier: the labels of its behaviours}, for tiers with at least two behaviours."""
    tiers: dict[str, list[int]] = {}
    for label, policy in enumerate(metadata.get("policies") or []):
        tiers.setdefault(str(policy.get("tier")), []).append(label)
    return {tier: labels for tier, labels in tiers.items() if len(labels) >= 2}


def uni_vs_multi(datasets: Sequence[str], algorithms: Sequence[str], out: str | Path,
                 seeds: Sequence[int] = (0,), budget: str = "standard", workers: int = 1,
                 report: Callable[[str], None] = print,
                 policies: str | Path | None = None) -> pd.DataFrame:
    """Train every (tier, uni behaviour or their union, algorithm, seed) policy; write
    ``uni-vs-multi.csv`` and one figure per dataset to ``out``; return the curves.

    ``policies``: the results store whose policies to reuse and add to (default
    ``out/policies.jsonl``). A downstream run's store already holds every behaviour's policy
    (the oracle's clusters), so only the unions are then trained."""
    out = Path(out)
    store = PolicyStore(policies if policies is not None else out / "policies.jsonl")
    jobs, meta = {}, []
    for dataset in datasets:
        data = catalog.load_dataset(dataset)
        pairs = tier_pairs(data.metadata)
        if not pairs:
            raise MbbenchError(f"{dataset}: no tier has two behaviours to compare")
        step_labels = data.broadcast(data.labels)
        for algorithm in algorithms:
            spec = spec_for(algorithm, budget)
            for seed in seeds:
                for tier, labels in pairs.items():
                    sets = {f"behaviour {b}": [b] for b in labels} | {"multi": labels}
                    for what, members in sets.items():
                        rows = np.flatnonzero(np.isin(step_labels, members))
                        key = policy_key(data.sha256(), rows_sha256(rows), spec.to_dict(), seed)
                        jobs.setdefault(key, PolicyJob(key, dataset, rows, spec, int(seed),
                                                       f"{algorithm} on {tier} {what}"))
                        meta.append({"dataset": dataset, "task": data.metadata.get("task"),
                                     "algorithm": algorithm, "seed": int(seed), "tier": tier,
                                     "set": "multi" if what == "multi" else "uni",
                                     "behaviour": what, "key": key})
    results = {k: store.get(k) for k in jobs}
    pending = [job for k, job in jobs.items() if results[k] is None]
    report(f"training {len(pending)} policies ({len(jobs) - len(pending)} already trained)")
    for result in run_parallel(train_policy, pending, workers=workers, desc="uni vs multi"):
        if isinstance(result, Crashed):
            result = {"key": result.job.key, "error": f"{result.job.what}: {result.reason}"}
        if "error" in result:
            raise MbbenchError(result["error"])
        store.put(result["key"], result)
        results[result["key"]] = result
    frame = _curves(meta, results)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "uni-vs-multi.csv", frame.to_csv(index=False))
    for task, part in frame.groupby("task"):
        _figure(part, out / f"uni-vs-multi-{task}.png", str(task))
    return frame


def _curves(meta: list[dict], results: dict[str, dict]) -> pd.DataFrame:
    rows = []
    scales = {}
    for entry in meta:
        if entry["dataset"] not in scales:
            scales[entry["dataset"]] = tier_scale(catalog.load_dataset(entry["dataset"]))
        scale = scales[entry["dataset"]]
        for point in results[entry["key"]]["curve"]:
            rows.append({**{k: v for k, v in entry.items() if k != "key"},
                         "step": point["step"], "return_mean": point["return_mean"],
                         "score": float(scale.normalise(point["return_mean"]))})
    return pd.DataFrame(rows)


def _figure(frame: pd.DataFrame, path: Path, task: str) -> None:
    plt = pyplot()

    panels = sorted({(a, t) for a, t in zip(frame["algorithm"], frame["tier"], strict=True)})
    fig, axes = plt.subplots(1, len(panels), squeeze=False, figsize=(3.2 * len(panels), 3))
    for ax, (algorithm, tier) in zip(axes[0], panels, strict=True):
        part = frame[(frame["algorithm"] == algorithm) & (frame["tier"] == tier)]
        for what, curve in part.groupby("behaviour"):
            mean = curve.groupby("step")["score"].mean()
            ax.plot(mean.index, mean.to_numpy(), marker=".", label=what,
                    linestyle="--" if what == "multi" else "-")
        ax.set_title(f"{task}: {algorithm}, {tier}", fontsize=8)
    save_curve_panels(fig, axes, path)
