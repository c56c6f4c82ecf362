"""``mbbench analyze robustness``: ARI and K of every given method as the data gets harder.

Each sweep (:data:`mbbench.generate.derive.SWEEPS`) turns one dataset into a series of
datasets derived from its own episodes (``<id>@<sweep>=<value>``); every point is evaluated by
the ordinary campaign, so every point is an ordinary result row in ``--results`` (its dataset
id holds the coordinates), stored labels and all, and an interrupted sweep resumes with the
missing rows. The ``transitions`` sweep measures runtime and peak memory against dataset size,
with the exponent of a power-law fit (time ~ transitions^b) per method. Its time is the
method's CPU time (``cpu_s``; its workers run one thread each): the sweeps run beside other
jobs, where wall time measures the machine's load as much as the method.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mbbench import catalog
from mbbench.atomic import read_json, write_json_atomic, write_text_atomic
from mbbench.evaluation.clustering import dataset_sha256, run_clustering
from mbbench.figures import pyplot, save_figure
from mbbench.generate import derive
from mbbench.generate.derive import SWEEPS, check_sweep, parse_point, point_id


def point_shas(base: str, points: Sequence[str], cache: Path) -> dict[str, str]:
    """The sha256 of every sweep point. A point's bytes follow from its base dataset's bytes,
    the derivation code and its id, so each is hashed once and kept in ``cache`` under all
    three: a resumed sweep does not derive and hash its 27 points again (minutes on Pen's 600k
    transitions), and a changed derivation hashes them anew."""
    code = hashlib.sha256(inspect.getsource(derive).encode()).hexdigest()[:16]
    prefix = f"{dataset_sha256(base)}:{code}"
    known = read_json(cache) if cache.is_file() else {}
    shas = {p: known.get(f"{prefix}:{p}") or dataset_sha256(p) for p in points}
    updated = {**known, **{f"{prefix}:{p}": sha for p, sha in shas.items()}}
    if updated != known:
        write_json_atomic(cache, updated)
    return shas


def robustness(dataset: str, methods: Sequence[str], seeds: Sequence[int],
               sweeps: Sequence[str], results: str | Path, out: str | Path,
               workers: int = 1, progress: bool = True,
               max_memory_gb: float | None = None) -> pd.DataFrame:
    """Evaluate every method on every sweep point; write ``robustness-<name>.csv`` and one
    figure per sweep to ``out``; return the per-point table (mean / std over seeds). With
    ``max_memory_gb`` a point whose method passes it is a failed row, not the end of the
    sweep (DBSCAN's neighbourhood graph on Hopper's 24k windows of 25 steps took ~20 GB and
    the OS killed the whole sweep)."""
    for sweep in sweeps:
        check_sweep(sweep)
    base = catalog.canonical_id(dataset)
    points = [point_id(base, sweep, value) for sweep in sweeps for value in SWEEPS[sweep]]
    # points whose data coincide (size=100 on a dataset of 40 episodes per behaviour is all
    # of it) are one measurement: run each distinct dataset once, report it at every point
    shas = point_shas(base, points, Path(f"{results}.points.json"))
    distinct = list({sha: p for p, sha in reversed(shas.items())}.values())
    rows = run_clustering(methods, distinct, seeds, results=results, workers=workers,
                         progress=progress, max_memory_gb=max_memory_gb,
                         shas={p: shas[p] for p in distinct})
    # keyed by the point run for each distinct dataset: a row that failed before reading its
    # data (a worker over the memory limit) has no dataset hash
    stands_for = {shas[p]: p for p in distinct}
    measured = {(r.method, r.dataset, r.seed): r for r in rows}
    names = [m if isinstance(m, str) else m.name for m in methods]  # names or plugin classes
    records = []
    for point in points:
        _, sweep, value = parse_point(point)
        size = catalog.load_dataset(point).n_transitions if sweep == "transitions" else None
        for method in names:
            for seed in seeds:
                row = measured[(method, stands_for[shas[point]], seed)]
                records.append({"sweep": sweep, "value": value, "method": method,
                                "seed": seed, "ok": row.ok, "ari": row.ari,
                                "k_estimated": row.k_estimated, "k_true": row.k_true,
                                "time_s": row.time_s, "cpu_s": row.cpu_s,
                                "peak_memory_mb": row.peak_memory_mb,
                                "transitions": size})
    frame = pd.DataFrame(records)
    table = (frame[frame["ok"]].groupby(["sweep", "value", "method"], sort=False)
             .agg(ari_mean=("ari", "mean"), ari_std=("ari", "std"),
                  k_mean=("k_estimated", "mean"), k_true=("k_true", "first"),
                  time_s=("time_s", "mean"), cpu_s=("cpu_s", "mean"),
                  peak_memory_mb=("peak_memory_mb", "max"),
                  transitions=("transitions", "first"), seeds=("seed", "count"))
             .reset_index())
    # transitions budgets past the dataset's size are the whole dataset again: one point
    repeated = (table["sweep"] == "transitions") & table.duplicated(["sweep", "method",
                                                                     "transitions"])
    table = table[~repeated].reset_index(drop=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = base.replace("/", "_")
    write_text_atomic(out / f"robustness-{name}.csv", table.to_csv(index=False))
    for sweep, part in table.groupby("sweep", sort=False):
        _figure(part, sweep, out / f"robustness-{name}-{sweep}.png", base)
    return table


def scaling_exponents(table: pd.DataFrame) -> dict[str, float]:
    """Per method, b of CPU time ~ transitions^b fitted on the ``transitions`` sweep (log-log)."""
    part = table[(table["sweep"] == "transitions") & table["cpu_s"].notna()]
    exponents = {}
    for method, points in part.groupby("method"):
        if len(points) >= 2:
            slope, _ = np.polyfit(np.log(points["transitions"].astype(float)),
                                  np.log(points["cpu_s"].clip(lower=1e-6)), 1)
            exponents[str(method)] = float(slope)
    return exponents


#: Sweeps whose value 0 stands for the dataset as it is (all episodes, whole episodes).
WHOLE = {"size": "all", "length": "whole"}
#: Sweeps whose values grow geometrically: drawn on a log axis.
LOG_AXIS = {"imbalance", "size", "length"}


def sweep_positions(sweep: str, values: pd.Series) -> pd.Series:
    """Where each sweep value sits on the x axis: for :data:`WHOLE`'s sweeps, 0 ("as it is")
    goes at twice the largest value, to the right of the rest on the log axis, not at 0."""
    if sweep not in WHOLE:
        return values
    largest = values[values > 0].max() if (values > 0).any() else 1.0
    return values.where(values > 0, 2 * largest)


def _figure(part: pd.DataFrame, sweep: str, path: Path, base: str) -> None:
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    runtime = sweep == "transitions"
    exponents = scaling_exponents(part) if runtime else {}
    part = part.assign(position=sweep_positions(sweep, part["value"]))
    part = part.sort_values("transitions" if runtime else "position", kind="stable")
    for method, curve in part.groupby("method", sort=True):
        x = curve["transitions"] if runtime else curve["position"]
        label = f"{method} (b = {exponents[method]:.2f})" if method in exponents else method
        if runtime:
            axes[0].loglog(x, curve["cpu_s"], marker=".", label=label)
            axes[1].loglog(x, curve["peak_memory_mb"].clip(lower=1), marker=".", label=method)
        else:
            axes[0].errorbar(x, curve["ari_mean"], yerr=curve["ari_std"].fillna(0),
                             marker=".", capsize=2, label=method)
            axes[1].plot(x, curve["k_mean"], marker=".", label=method)
    if runtime:
        axes[0].set_ylabel("CPU time (s)")
        axes[1].set_ylabel("peak extra memory (MB)")
        for ax in axes:
            ax.set_xlabel("transitions")
    else:
        axes[0].set_ylabel("ARI")
        axes[1].set_ylabel("estimated K")
        truth = part.drop_duplicates("value")
        axes[1].plot(truth["position"], truth["k_true"], color="grey", linestyle=":",
                     linewidth=1, label="true K")
        for ax in axes:
            ax.set_xlabel(sweep)
            if sweep in LOG_AXIS:
                ax.set_xscale("log")
            ax.set_xticks(truth["position"], [WHOLE[sweep] if sweep in WHOLE and v == 0
                                              else f"{v:g}" for v in truth["value"]])
            ax.minorticks_off()
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{base}: {sweep} sweep", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
