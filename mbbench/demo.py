"""`mbbench demo`: the benchmark's first impression, on real data in a few minutes.

It regenerates a reduced Hopper dataset from the committed zoo (the six standard behaviour
policies, ``episodes`` episodes each, with the standard collection noise and seeds), stores its
mixed and imbalanced variants as ``mbbench/hopper/demo-<variant>-vN``, runs every registered
method on them with one seed, prints the ARI table with the paper's Table 1 numbers for Hopper
beside it, and writes the markdown board and figure. ``toy=True`` keeps the older toy-only run
(every method on the three built-in toy datasets), which needs no simulator.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from mbbench import paper_numbers
from mbbench.board.ari import PAPER_COLUMNS
from mbbench.board.page import publish
from mbbench.data import Trajectories
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.rows import ResultRow
from mbbench.generate import manifest
from mbbench.generate.collect import first_episode_seed
from mbbench.generate.mix import store_versioned
from mbbench.generate.policy_io import load_policy
from mbbench.generate.rollout import run_episodes
from mbbench.generate.variants import build_variant
from mbbench.generate.zoo import selection_from_zoo
from mbbench.methods.registry import available_methods
from mbbench.tasks import MIX_SEED, get_task

DEMO_TASK = "hopper"
DEMO_VARIANTS = ("mixed", "imbalanced")
TOY_DATASETS = ("toy", "toy-imbalanced", "toy-noisy")


def demo_datasets(zoo: str | Path, episodes: int, progress: bool = True) -> list[str]:
    """Collect ``episodes`` per zoo policy and store the demo variants; return their ids."""
    task = get_task(DEMO_TASK)
    recipe = task.recipe("standard")
    selection = selection_from_zoo(zoo, task.name, "standard")
    parts = []
    for policy in tqdm(selection["policies"], desc="collect demo episodes",
                       disable=not progress, leave=False):
        rollouts = run_episodes(task, load_policy(policy["weights"]),
                                first_seed=first_episode_seed(policy["label"]),
                                sigma=recipe.exploration_sigma, n_envs=recipe.collect_envs,
                                n_episodes=episodes)
        parts.append(rollouts.data.with_labels(np.full(episodes, policy["label"])))
    metadata = {"task": task.name, "env_id": task.env_id, "domain": task.domain,
                "preset": "demo", "policies": selection["policies"],
                "algorithm": f"SB3 {recipe.algorithm}, 6 behaviour policies (zoo), "
                             f"N(0, {recipe.exploration_sigma:g}) exploration noise"}
    joined = Trajectories.concatenate(parts, metadata=metadata)
    mixed = joined.select_episodes(np.random.default_rng([MIX_SEED, 3]).permutation(
        joined.n_episodes))
    ids = []
    for index, variant in enumerate(DEMO_VARIANTS):
        data = build_variant(mixed, variant, np.random.default_rng([MIX_SEED, index]))
        dataset_id, _ = store_versioned(
            data, f"mbbench/{task.name}/demo-{variant}", [manifest.read_manifest()],
            f"mbbench demo: {variant} Hopper, {episodes} episodes per zoo policy",
            {"task": task.name, "preset": "demo", "variant": variant})
        ids.append(dataset_id)
    return ids


def paper_beside_ours(rows: list[ResultRow]) -> str:
    """Hopper's row of the paper's Table 1 next to the demo's ARI for the same columns."""
    ours = {}
    for row in rows:
        if row.ok and row.params.get("selection") != "oracle":
            ours.setdefault((row.method, row.variant), []).append(row.ari)
    lines = ["Beside the paper (Table 1, Hopper; the paper's datasets are larger and its own):",
             f"  {'column':<16} {'paper':>6} {'demo':>6}"]
    for (label, method, variant), published in zip(PAPER_COLUMNS, paper_numbers.TABLE1[DEMO_TASK],
                                                   strict=True):
        got = ours.get((method, variant))
        cell = f"{np.mean(got):6.3f}" if got else "     —"
        lines.append(f"  {label:<16} {published:6.3f} {cell}")
    return "\n".join(lines)


def run_demo(out: str | Path, zoo: str | Path = "zoo", episodes: int = 20, seeds: int = 1,
             workers: int = 2, toy: bool = False, report: Callable[[str], None] = print,
             methods: Sequence[str] | None = None) -> Path:
    """The whole demo (every registered method, or ``methods``); returns the board's path."""
    out = Path(out)
    results = out / "results.jsonl"
    methods = list(methods) if methods else list(available_methods())
    if toy:
        datasets = list(TOY_DATASETS)
    else:
        report(f"mbbench demo: regenerating a reduced standard Hopper ({episodes} episodes per "
               f"behaviour policy) from {zoo}")
        datasets = demo_datasets(zoo, episodes)
    report(f"running {len(methods)} methods x {len(datasets)} datasets x {seeds} seed(s) "
           f"-> {results}")
    rows = run_clustering(methods, datasets, list(range(seeds)), results=results,
                         workers=workers, progress=True)
    target = publish([results], out, manifest_path=None)
    report(target.read_text().split("![ARI per dataset")[0].rstrip())
    if not toy:
        report(paper_beside_ours(rows))
    report(f"\nfull leaderboard: {target} (figure: {out / 'ari.png'})")
    return target
