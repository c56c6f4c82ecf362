"""A downstream campaign (`mbbench downstream`): policies learned from a method's clusters
against the policy learned from the whole dataset (the paper's appendix H, Table 7).

For every (method, dataset, algorithm, seed) one row of kind ``"downstream"`` with four
headline numbers, each a policy's final online return, also on the dataset's tier scale
(0 = the tier floor, 1 = the best behaviour policy) and D4RL's where it has references:

* **Multi**: the policy learned from the whole dataset;
* **Uni\\***: the best of the clusters' policies by online evaluation (the paper's);
* **Uni-offline**: the policy of the cluster whose episodes have the highest mean return in the
  data, chosen without any online evaluation;
* **Oracle Uni\\***: the best policy over the true behaviours.

The method's labels come from the results store when an earlier ``mbbench run`` kept them for
the same method, params, dataset sha and seed; otherwise the method runs first (through the
same campaign as ``mbbench run``, with ``--reuse-extractions``, so its ARI row and labels are
stored too). ``oracle`` uses
the ground-truth labels. Clusters under ``min_share`` of the transitions are recorded and
skipped. Policies are identified by their training rows (:mod:`.policies`): each is trained
once, however many rows need it, and a killed campaign resumes with the missing ones. Seed
``s`` is both the clustering seed and every policy's training seed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mbbench import catalog
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.evaluation.budgets import spec_for
from mbbench.evaluation.clustering import DEFAULT_RESULTS, run_clustering
from mbbench.evaluation.clusters import MIN_SHARE, Cluster, clusters, uni_offline
from mbbench.evaluation.evaluate import load_cached
from mbbench.evaluation.labels import LabelStore, labels_sha256
from mbbench.evaluation.policies import PolicyStore, policy_key, rows_sha256
from mbbench.evaluation.results import ResultStore
from mbbench.evaluation.rows import ResultRow
from mbbench.evaluation.scores import TierScale, d4rl_score, tier_scale
from mbbench.methods.registry import get_method
from mbbench.offline_rl.policy import TrainingSpec, train_and_evaluate
from mbbench.parallel import Crashed, run_parallel
from mbbench.provenance import DOWNSTREAM_PACKAGES, row_provenance
from mbbench.tasks import Task, get_task

ORACLE = "oracle"
HEADLINES = ("multi", "uni_star", "uni_offline", "oracle_uni_star")
@dataclass(frozen=True)
class PolicyJob:
    """One policy to train and evaluate: everything a worker process needs."""

    key: str
    dataset: str
    rows: np.ndarray  # transition indices of its training set
    spec: TrainingSpec
    seed: int
    what: str  # "Multi", "cluster 3 of kmeans-taat", ... (for messages)
    resume_path: str | None = None  # the trainer's state between runs (PolicyStore.partial)


@dataclass(frozen=True)
class _Plan:
    """One downstream row to produce: its identity-bearing row and its training sets."""

    row: ResultRow
    multi: str  # policy keys
    kept: list[tuple[Cluster, str]]
    skipped: dict[int, int]
    oracle: list[tuple[Cluster, str]]


def dataset_task(data: Trajectories) -> Task:
    """The task whose environment evaluates policies learned from ``data``; a dataset made in
    another environment (an older Adroit reward, another task's env) is refused."""
    meta = data.metadata
    name = meta.get("id", "dataset")
    if not meta.get("task"):
        raise MbbenchError(f"{name}: the dataset names no task, so its policies cannot be "
                           "evaluated online")
    task = get_task(meta["task"])
    if meta.get("env_id") not in (None, task.env_id):
        raise MbbenchError(f"{name}: made in {meta['env_id']!r}, but task {task.name!r} "
                           f"evaluates in {task.env_id!r}; regenerate the dataset")
    return task


def train_policy(job: PolicyJob) -> dict[str, Any]:
    """Train and evaluate one policy; any failure (a diverging loss included) is returned as
    ``{"key", "error"}`` so the campaign goes on."""
    start = time.perf_counter()
    try:
        data = load_cached(job.dataset)
        curve = train_and_evaluate(dataset_task(data), data, job.rows, job.spec, job.seed,
                                   resume_path=job.resume_path)
    except Exception as exc:  # one failed policy must not stop the campaign
        return {"key": job.key, "error": f"{job.what}: {type(exc).__name__}: {exc}"}
    return {"key": job.key, "curve": curve, "transitions": int(job.rows.size),
            "time_s": time.perf_counter() - start}


def run_downstream(
    methods: Sequence[str],
    datasets: Sequence[str],
    algorithms: Sequence[str],
    seeds: Sequence[int] = (0,),
    budget: str = "standard",
    backend: str = "torch",
    steps: int | None = None,
    eval_every: int | None = None,
    eval_episodes: int | None = None,
    params: dict[str, dict[str, Any]] | None = None,
    results: str | Path = DEFAULT_RESULTS,
    min_share: float = MIN_SHARE,
    workers: int = 1,
    parallel_backend: str = "loky",
    force: bool = False,
    progress: bool = True,
    max_memory_gb: float | None = None,
    reuse: Sequence[str | Path] = (),
    report: Callable[[str], None] = print,
) -> list[ResultRow]:
    """Produce every (method, dataset, algorithm, seed) downstream row; return them (rows
    already stored with status ok are served from the store unless ``force``, or unless they
    were made on the clusters of an older ``revision`` of the method). ``reuse``:
    other results stores (the budget ladder's ``budget.jsonl``) whose trained policies are
    taken, not retrained, where their keys match."""
    specs = [spec_for(a, budget, backend, steps=steps, eval_every=eval_every,
                      eval_episodes=eval_episodes) for a in algorithms]
    methods = list(dict.fromkeys(methods))
    clustering = [m for m in methods if m != ORACLE]
    for method in clustering:
        get_method(method)  # an unregistered method fails before any work
    params = params or {}
    ids = [catalog.canonical_id(d) for d in datasets]
    loaded = {d: load_cached(d) for d in ids}
    for dataset, data in loaded.items():
        dataset_task(data)
        if not data.has_labels:
            raise MbbenchError(f"{dataset}: no ground-truth labels on every episode (needed "
                               "for Oracle Uni* and the oracle)")
    store, policies = ResultStore(results), PolicyStore(results)
    done = {} if force else {r.identity(): r for r in store.read() if r.ok}
    labelled = _labels(clustering, ids, seeds, params, results, workers, parallel_backend,
                       progress, max_memory_gb)
    rows, plans, jobs = [], [], {}
    for method in methods:
        for dataset in ids:
            data = loaded[dataset]
            for seed in seeds:
                source = _label_source(method, data, seed, labelled, LabelStore(results))
                for spec in specs:
                    plan = _plan(method, data, dataset, seed, spec, source, min_share, jobs)
                    cached = done.get(plan.row.identity())
                    # a row on the clusters of an older revision of the method is not served
                    if cached is not None and cached.method_revision >= plan.row.method_revision:
                        cached.cached = True
                        rows.append(cached)
                    else:
                        plans.append(plan)
    needed = {k for p in plans if p.row.error is None
              for k in [p.multi, *(key for _, key in p.kept + p.oracle)]}
    others = [PolicyStore(path) for path in reuse]
    outcomes = {k: policies.get(k) or policies.adopt(k, others) for k in needed}
    pending = [policies.resumable(jobs[k]) for k in sorted(needed) if outcomes[k] is None]
    if pending:
        report(f"training {len(pending)} policies ({len(needed) - len(pending)} already "
               "trained)")
    for result in run_parallel(train_policy, pending, workers=workers, backend=parallel_backend,
                               progress=progress, desc="training policies",
                               max_memory_gb=max_memory_gb):
        if isinstance(result, Crashed):
            result = {"key": result.job.key, "error": f"{result.job.what}: {result.reason}"}
        if "error" not in result:
            policies.put(result["key"], result)
        outcomes[result["key"]] = result
    for plan in plans:
        row = _assemble(plan, loaded[plan.row.dataset], outcomes)
        store.append(row)
        rows.append(row)
    return rows


def format_downstream(rows: Sequence[ResultRow]) -> str:
    """A plain-text table of downstream rows: tier-scale scores of the four headlines."""
    header = (f"{'method':<16} {'dataset':<34} {'algo':<6} {'seed':>4} {'status':<7} "
              f"{'Multi':>6} {'Uni*':>6} {'Uni-off':>7} {'Oracle':>6} {'time s':>7}")
    lines = [header, "-" * len(header)]
    for r in sorted(rows, key=lambda r: (r.dataset, r.training["algorithm"], r.method, r.seed)):
        if r.ok:
            multi, star, offline, oracle = (r.downstream[h]["score"] for h in HEADLINES)
            cells = (f"{multi:6.3f} {star:6.3f} {offline:7.3f} {oracle:6.3f} "
                     f"{r.time_s or 0.0:7.1f}")
        else:
            cells = f"failed: {r.error}"
        status = "cached" if r.cached else r.status
        lines.append(f"{r.method:<16} {r.dataset:<34} {r.training['algorithm']:<6} "
                     f"{r.seed:>4} {status:<7} {cells}")
    return "\n".join(lines)


def _labels(methods: Sequence[str], datasets: Sequence[str], seeds: Sequence[int],
            params: dict[str, dict[str, Any]], results: str | Path, workers: int,
            backend: str, progress: bool, max_memory_gb: float | None
            ) -> dict[tuple[str, str, int], ResultRow]:
    """The clustering rows of every (method, dataset, seed): stored ones, or run now (a staged
    method from its stored first stage where the store has it: the same labels, cheaper)."""
    if not methods:
        return {}
    rows = run_clustering(methods, datasets, seeds, params, results, workers=workers,
                         backend=backend, progress=progress, max_memory_gb=max_memory_gb,
                         reuse_extractions=True)
    return {(r.method, r.dataset, r.seed): r for r in rows}


def _label_source(method: str, data: Trajectories, seed: int,
                  labelled: dict[tuple[str, str, int], ResultRow], label_store: LabelStore
                  ) -> tuple[np.ndarray | None, ResultRow | None, str | None]:
    """(labels, their clustering row, or an error): the oracle's are the ground truth."""
    if method == ORACLE:
        return data.labels, None, None
    row = labelled[(method, data.metadata["id"], seed)]
    if not row.ok:
        return None, row, f"clustering failed: {row.error}"
    try:
        return label_store.load(row), row, None
    except MbbenchError as exc:
        return None, row, f"labels: {exc}"


def _plan(method: str, data: Trajectories, dataset: str, seed: int, spec: TrainingSpec,
          source: tuple, min_share: float, jobs: dict[str, PolicyJob]) -> _Plan:
    """The row to produce and its policies (added to ``jobs`` by key)."""
    labels, clustering_row, error = source
    training = {**spec.to_dict(), "min_share": min_share}
    meta = data.metadata
    row = ResultRow(method=method, dataset=dataset, seed=int(seed), kind="downstream",
                    params=dict(clustering_row.params) if clustering_row else {},
                    track=clustering_row.track if clustering_row else "oracle",
                    method_revision=clustering_row.method_revision if clustering_row else 0,
                    dataset_sha256=data.sha256(), task=meta.get("task"),
                    preset=meta.get("preset"), variant=meta.get("variant"),
                    training=training, error=error, **row_provenance(DOWNSTREAM_PACKAGES))

    def key_of(rows: np.ndarray, what: str) -> str:
        key = policy_key(row.dataset_sha256, rows_sha256(rows), spec.to_dict(), seed)
        jobs.setdefault(key, PolicyJob(key, dataset, rows, spec, int(seed), what))
        return key

    multi = key_of(np.arange(data.n_transitions), f"{spec.algorithm} Multi on {dataset}")
    truth, _ = clusters(data, data.labels, min_share)
    oracle = [(c, key_of(c.rows, f"{spec.algorithm} on behaviour {c.label} of {dataset}"))
              for c in truth]
    if labels is None:
        return _Plan(row, multi, [], {}, oracle)
    row.labels_sha256 = labels_sha256(labels)
    kept, skipped = clusters(data, labels, min_share)
    kept_keys = [(c, key_of(c.rows, f"{spec.algorithm} on cluster {c.label} of {method}, "
                                    f"{dataset}"))
                 for c in kept]
    return _Plan(row, multi, kept_keys, skipped, oracle)


def _assemble(plan: _Plan, data: Trajectories, outcomes: dict[str, dict | None]) -> ResultRow:
    """Fill the planned row from its policies' results (failed if any of them failed)."""
    row = plan.row
    if row.error is not None:
        return row
    errors = sorted({outcomes[k]["error"] for k in _keys(plan) if "error" in outcomes[k]})
    if errors:
        row.error = "; ".join(errors)
        return row
    scale = tier_scale(data)
    task = row.task or ""

    def entry(cluster: Cluster | None, key: str) -> dict[str, Any]:
        return _policy_entry(outcomes[key], cluster, scale, task)

    cluster_entries = [entry(c, k) for c, k in plan.kept]
    oracle_entries = [entry(c, k) for c, k in plan.oracle]
    if not cluster_entries:
        row.error = "no cluster is large enough to train on"
        return row
    chosen = uni_offline([c for c, _ in plan.kept]).label
    row.downstream = {
        "multi": entry(None, plan.multi),
        "uni_star": max(cluster_entries, key=lambda e: e["score"]),
        "uni_offline": next(e for e in cluster_entries if e["cluster"] == chosen),
        "oracle_uni_star": max(oracle_entries, key=lambda e: e["score"]),
        "clusters": cluster_entries, "behaviours": oracle_entries,
        "skipped_clusters": {str(k): v for k, v in plan.skipped.items()},
        "scale": dataclasses.asdict(scale),
    }
    row.time_s = float(sum(outcomes[k].get("time_s", 0.0) for k in _keys(plan)))
    row.status = "ok"
    return row


def _keys(plan: _Plan) -> list[str]:
    return [plan.multi, *(k for _, k in plan.kept + plan.oracle)]


def _policy_entry(result: dict[str, Any], cluster: Cluster | None, scale: TierScale,
                  task: str) -> dict[str, Any]:
    final = result["curve"][-1]
    d4rl = d4rl_score(task, final["return_mean"]) if task else None
    return {
        "cluster": None if cluster is None else cluster.label,
        "transitions": result["transitions"],
        "episodes": None if cluster is None else cluster.episodes,
        "data_return": None if cluster is None else cluster.mean_return,
        **final,
        "score": float(scale.normalise(final["return_mean"])),
        "d4rl": None if d4rl is None else float(d4rl),
        "curve": [{**point, "score": float(scale.normalise(point["return_mean"]))}
                  for point in result["curve"]],
    }
