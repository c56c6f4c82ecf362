"""The ``mbbench`` command: a thin layer over functions that the tests call directly.

User mistakes (:class:`~mbbench.errors.MbbenchError`) print as one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

from mbbench import catalog, d4rl_io, storage
from mbbench.errors import MbbenchError
from mbbench.layout import ANALYSES_FOLDER, BOARD_FOLDER, RESULTS_FOLDER
from mbbench.offline_rl.algorithms import ALGORITHMS

EXIT_USER_ERROR = 2


def _cmd_datasets(args: argparse.Namespace) -> None:
    ids = storage.list_datasets(args.prefix)
    print(f"datasets under {storage.datasets_root()}:")
    if not ids:
        print("  (none; try `mbbench import FILE --id ID` or `mbbench info toy`)")
        return
    rows = [storage.read_summary(i) for i in ids]
    width = max(len(r["id"]) for r in rows)
    sha_len = 64 if args.full_sha else 12
    print(f"  {'id':<{width}}  {'episodes':>8}  {'steps':>10}  labels  sha256")
    for r in rows:
        labels = "yes" if r["labels_present"] else "no"
        print(f"  {r['id']:<{width}}  {r['episodes']:>8}  {r['steps']:>10}  {labels:<6}  "
              f"{r['sha256'][:sha_len]}")


def _cmd_info(args: argparse.Namespace) -> None:
    data = catalog.load_dataset(args.id, verify=args.verify)
    summary = data.summary()
    meta = data.metadata
    fields = {"dataset": catalog.canonical_id(args.id)}
    fields.update({k: meta[k] for k in ("task", "env_id", "preset", "variant") if k in meta})
    per_label = ("episodes_per_label", "mean_return_per_label")
    fields.update({k: v for k, v in summary.items() if k not in per_label})
    fields["sha256"] = data.sha256() + ("  (verified)" if args.verify else "")
    width = max(map(len, fields))
    for key, value in fields.items():
        print(f"{key:<{width}}  {value}")
    policies = meta.get("policies", [])
    if summary["episodes_per_label"]:
        # "evaluated": the deterministic policy's return when it was selected; "collected": the
        # mean return of this dataset's episodes, which carry the exploration noise.
        print("behaviours:")
        print(f"  {'label':>5}  {'episodes':>8}  {'tier':<12}  {'evaluated':>9}  "
              f"{'collected':>9}  policy")
        for label, count in summary["episodes_per_label"].items():
            policy = policies[label] if label < len(policies) else {}
            evaluated = policy.get("return_mean")
            print(f"  {label:>5}  {count:>8}  {str(policy.get('tier', '-')):<12}  "
                  f"{'-' if evaluated is None else f'{evaluated:.1f}':>9}  "
                  f"{summary['mean_return_per_label'][label]:>9.1f}  "
                  f"{policy.get('policy_id', '-')}")
        if "selection" in meta and len(policies) == len(summary["episodes_per_label"]):
            from mbbench.generate.mix import collected_tiers, format_collected_tiers

            selection = {**meta["selection"], "policies": policies}
            print(format_collected_tiers(collected_tiers(data, selection)))
    if args.json:
        print(json.dumps({**summary, "metadata": meta}, indent=2, default=str))


def _cmd_import(args: argparse.Namespace) -> None:
    stores = [Path(f) for f in args.file]
    if all(s.is_dir() for s in stores):  # trifinger-rl-datasets' Zarr stores
        from mbbench.trifinger_io import import_trifinger, read_episode_labels

        labels = read_episode_labels(args.episode_labels) if args.episode_labels else None
        data = import_trifinger(stores, labels)
    elif len(stores) == 1 and args.episode_labels is None:
        data = d4rl_io.read_d4rl_file(stores[0], trust_pickle=args.trust_pickle)
    else:
        raise MbbenchError("import takes one D4RL-style file, or one or more TriFinger dataset "
                           "stores (folders); --episode-labels goes with a single store")
    if args.task:
        data = data.with_metadata(task=args.task)
    path = storage.save_dataset(data, args.id, overwrite=args.overwrite)
    print(f"imported {', '.join(args.file)} as {args.id}: {data.n_episodes} episodes, "
          f"{data.n_transitions} transitions, sha256 {data.sha256()[:12]} -> {path}")


def _cmd_export(args: argparse.Namespace) -> None:
    data = catalog.load_dataset(args.id)
    d4rl_io.write_npz(data, args.file)
    print(f"exported {catalog.canonical_id(args.id)} to {args.file}")


def _cmd_methods(args: argparse.Namespace) -> None:
    import inspect

    from mbbench.methods.registry import broken_plugins, describe_methods, get_method

    if args.name:  # one method: its whole docstring, hyperparameters documented there
        cls = get_method(args.name)
        print(f"{cls.name}  [{'given-k' if cls.needs_k else 'estimates-k'}]")
        print(inspect.getdoc(cls) or "(no docstring)")
        section = "Parameters\n----------"
        if section not in (inspect.getdoc(cls) or ""):  # documented on its bases or configs
            for base in cls.__mro__[1:]:
                own = inspect.cleandoc(vars(base).get("__doc__") or "")
                if section in own:
                    print(f"\n{base.__name__}:\n{own}")
        print("\ndefaults: " + ", ".join(f"{k}={v!r}" for k, v in cls.param_defaults().items()))
        return
    for row in describe_methods():
        print(f"{row['name']}  [{row['track']}]  from {row['source']}")
        if row["summary"]:
            print(f"    {row['summary']}")
        params = ", ".join(f"{k}={v!r}" for k, v in row["params"].items()) or "(none)"
        print(f"    params: {params}")
    for name, reason in broken_plugins().items():
        print(f"{name}  [not loaded]  {reason}")
    print("`mbbench methods NAME` documents one method's hyperparameters.")


def _cmd_check(args: argparse.Namespace) -> None:
    from mbbench.conformance import CHECKS
    from mbbench.methods.registry import get_method

    get_method(args.name)  # an unknown name fails here, listing the known ones
    failed = 0
    for check in CHECKS:
        try:
            check(args.name)
            outcome = "ok"
        except AssertionError as exc:
            failed += 1
            outcome = f"FAILED: {exc}".splitlines()[0] if str(exc) else "FAILED"
        except Exception as exc:  # a method that raises fails the check, naming the error
            failed += 1
            outcome = f"FAILED: {type(exc).__name__}: {exc}".splitlines()[0]
        print(f"  {check.__name__.removeprefix('check_'):<50} {outcome}")
    print(f"{args.name}: {len(CHECKS) - failed} of {len(CHECKS)} checks passed")
    if failed:
        raise SystemExit(1)


def _seeds(args: argparse.Namespace) -> list[int]:
    if args.seeds < 1:
        raise MbbenchError(f"--seeds must be >= 1, got {args.seeds}")
    return list(range(args.first_seed, args.first_seed + args.seeds))


def _cmd_run(args: argparse.Namespace) -> None:
    from mbbench.evaluation.clustering import format_rows, run_clustering, split_params
    from mbbench.methods.base import parse_param_list
    from mbbench.methods.registry import get_method

    names = _comma_list(args.method)
    classes = [get_method(name) for name in names]
    params = split_params(classes, parse_param_list(args.param))
    rows = run_clustering(
        names, catalog.resolve_many(args.dataset), _seeds(args), params, args.results,
        workers=args.workers, backend=args.backend, time_limit=args.time_limit,
        force=args.force, progress=not args.quiet, max_memory_gb=args.max_memory,
        reuse_extractions=args.reuse_extractions,
    )
    print(format_rows(rows))
    print(f"results: {args.results}")


def _comma_list(spec: str) -> list[str]:
    """The items of a comma-separated argument (``M`` or ``M1,M2``; blanks dropped)."""
    return [m.strip() for m in spec.split(",") if m.strip()]


def _cmd_downstream(args: argparse.Namespace) -> None:
    from mbbench.evaluation.clustering import split_params
    from mbbench.evaluation.downstream import ORACLE, format_downstream, run_downstream
    from mbbench.methods.base import parse_param_list
    from mbbench.methods.registry import get_method

    names = _comma_list(args.method)
    classes = [get_method(name) for name in names if name != ORACLE]
    rows = run_downstream(
        names, catalog.resolve_many(args.dataset),
        [a.strip() for a in args.algos.split(",") if a.strip()], _seeds(args),
        budget=args.budget, backend=args.backend, steps=args.steps, eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        params=split_params(classes, parse_param_list(args.param)), results=args.results,
        min_share=args.min_share, workers=args.workers, parallel_backend=args.parallel,
        force=args.force, progress=not args.quiet, max_memory_gb=args.max_memory,
        reuse=args.reuse_policies,
    )
    print(format_downstream(rows))
    print(f"results: {args.results}")


def _cmd_analyze(args: argparse.Namespace) -> None:
    datasets = catalog.resolve_many(args.dataset)
    if args.which == "robustness":
        from mbbench.analyze.robustness import robustness, scaling_exponents
        from mbbench.generate.derive import SWEEPS

        if not args.method:
            raise MbbenchError("analyze robustness needs --method M[,M2]")
        sweeps = list(SWEEPS) if args.sweeps == "all" else args.sweeps.split(",")
        results = args.results[0] if args.results else str(Path(args.out) / "robustness.jsonl")
        for dataset in datasets:
            table = robustness(dataset, args.method.split(","), list(range(args.seeds)),
                               sweeps, results, args.out, args.workers,
                               max_memory_gb=args.max_memory)
            print(table.round(3).to_string(index=False))
            for method, b in scaling_exponents(table).items():
                print(f"{method}: time ~ transitions^{b:.2f}")
        print(f"rows: {results}; tables and figures: {args.out}")
        return
    if args.which == "rebuild":
        from mbbench.analyze.rebuild_check import rebuild_check

        if not args.results:
            raise MbbenchError("analyze rebuild needs --results FILE: the store of the rows on "
                               "the rebuild")
        table = rebuild_check(datasets, _results_files(args.board_results), args.results[0],
                              args.out, args.seeds, args.workers, args.max_memory,
                              command="mbbench " + " ".join(sys.argv[1:]))
        print(table.round(3).to_string(index=False))
        return
    if args.which == "budget":
        from mbbench.analyze.budget import budget_ladder, ladder_table, parse_steps

        algos = [a.strip() for a in (args.algos or ",".join(ALGORITHMS)).split(",") if a.strip()]
        frame = budget_ladder(datasets, algos, args.out, list(range(args.seeds)),
                              parse_steps(args.steps), args.episodes, args.workers,
                              command="mbbench " + " ".join(a for a in sys.argv[1:]
                                                            if a != "--no-train"),
                              train=not args.no_train)
        table = ladder_table(frame)
        print(table.round(3).to_string(index=False) if not table.empty
              else "no (task, algorithm) is complete yet")
        print(f"wrote {Path(args.out) / 'budget.md'}, budget.csv and the figures")
        return
    if args.which == "uni-vs-multi":
        from mbbench.analyze.uni_vs_multi import uni_vs_multi

        algos = [a.strip() for a in (args.algos or "bc,iql").split(",") if a.strip()]
        frame = uni_vs_multi(datasets, algos, args.out, list(range(args.seeds)), args.budget,
                             args.workers, policies=args.results[0] if args.results else None)
        final = frame[frame["step"] == frame["step"].max()]
        print(final.groupby(["task", "algorithm", "tier", "behaviour"])["score"].mean()
              .round(3).to_string())
        print(f"wrote {Path(args.out) / 'uni-vs-multi.csv'}")
        return
    from mbbench.analyze.report import analyze_paper

    target = analyze_paper(datasets, args.out,
                           _results_files(args.results) if args.results is not None else [],
                           per_behaviour=args.actions_per_behaviour,
                           pair_actions=args.pair_actions, runs=args.runs, z=args.z,
                           options="".join(f" {a}" for a in (["--results", *args.results]
                                                              if args.results is not None
                                                              else [])),
                           update=args.update)
    print(f"wrote {target}")


def _cmd_rescore(args: argparse.Namespace) -> None:
    from mbbench.evaluation.rescore import format_rescore, rescore

    results = _results_files(args.results)
    found = rescore(results, write=args.write)
    print(format_rescore(found))
    differs = sum(r.outcome == "differs" for r in found)
    errors = sum(r.outcome == "error" for r in found)
    if args.write and differs:
        print(f"rewrote the scores of {differs} row(s)")
    if errors or (differs and not args.write):
        raise MbbenchError(f"{differs} row(s) differ from their stored labels' scores, "
                           f"{errors} could not be rescored")


def _results_files(given: list[str] | None) -> list[str]:
    results = given or sorted(str(p) for p in Path(RESULTS_FOLDER).glob("*.jsonl"))
    if not results:
        raise MbbenchError(f"no results files given and none in {RESULTS_FOLDER}/")
    return results


def _cmd_leaderboard(args: argparse.Namespace) -> None:
    from mbbench.board.page import publish

    manifest = args.manifest
    if manifest is None and Path("zoo/datasets.json").is_file():
        manifest = "zoo/datasets.json"
    target = publish(_results_files(args.results), args.out, note=args.note,
                     manifest_path=manifest if manifest != "none" else None)
    print(f"wrote {target}")
    if args.print:
        print(target.read_text())


def _cmd_demo(args: argparse.Namespace) -> None:
    from mbbench.demo import run_demo

    seeds = args.seeds if args.seeds is not None else (2 if args.toy else 1)
    run_demo(args.out, zoo=args.zoo, episodes=args.episodes, seeds=seeds,
             workers=args.workers, toy=args.toy,
             methods=_comma_list(args.method) if args.method else None)


def _cmd_generate(args: argparse.Namespace) -> None:
    from mbbench.generate.pipeline import Generation, default_workdir, generate, generation_tasks

    gen = Generation(
        tasks=generation_tasks(args.task, args.preset), preset=args.preset, stage=args.stage,
        workers=args.workers, backend=args.backend,
        from_zoo=Path(args.from_zoo) if args.from_zoo else None,
        export_zoo=Path(args.export_zoo) if args.export_zoo else None,
        workdir=Path(args.workdir) if args.workdir else default_workdir(),
        progress=not args.quiet, max_memory_gb=args.max_memory,
        record_rebuild=args.record_rebuild,
    )
    print(f"mbbench generate: {', '.join(gen.tasks)} ({gen.preset} preset, stage {gen.stage}); "
          f"work files under {gen.workdir}, datasets under {storage.datasets_root()}")
    generate(gen)


def _cmd_adopt_rebuild(args: argparse.Namespace) -> None:
    from mbbench.generate import manifest

    ids = [catalog.canonical_id(i) for i in _comma_list(args.ids)]
    for adopted, original in manifest.adopt_rebuilds(ids, args.manifest).items():
        print(f"  {adopted}: the board's version now (supersedes {original}, whose rows stay "
              "as another build's)")


def _cmd_verify(args: argparse.Namespace) -> None:
    from mbbench.generate import manifest

    rows = manifest.verify(args.manifest, args.ids or None)
    width = max(len(r["id"]) for r in rows)
    for r in rows:
        if r["status"] in ("superseded", "rebuild"):
            detail = f"not checked: {'by' if r['status'] == 'superseded' else 'of'} {r['actual']}"
        elif r["status"] == "unreadable":
            detail = f"local {r['actual']}"
        else:
            detail = f"local {r['actual'][:12] or '-'}"
        print(f"  {r['id']:<{width}}  {r['status']:<14}  manifest {r['expected'][:12]}  {detail}")
        if r.get("detail"):
            print(f"  {'':<{width}}  {r['detail']}")
    bad = [r for r in rows if r["status"] in ("mismatch", "not-equivalent", "unreadable")]
    missing = [r for r in rows if r["status"] == "missing"]
    same = [r for r in rows if r["status"] in ("ok", "equivalent")]
    print(f"{sum(r['status'] == 'ok' for r in rows)} ok, "
          f"{sum(r['status'] == 'equivalent' for r in rows)} equivalent (other bytes), "
          f"{len(bad)} bad, {len(missing)} missing, "
          f"{len(rows) - len(same) - len(bad) - len(missing)} not checked (superseded or "
          "rebuilds)")
    if bad or (missing and args.ids):
        raise MbbenchError(f"{len(bad)} dataset(s) differ from the manifest, "
                           f"{len(missing)} missing")


def _cmd_fingerprint(args: argparse.Namespace) -> None:
    from mbbench.generate import fingerprint, manifest

    path = args.manifest or ("zoo/datasets.json" if args.record else None)
    if args.measure_tolerance:
        datasets = [catalog.canonical_id(i) for i in args.ids]
        loaded = [catalog.load_dataset(i) for i in datasets]
        tasks = {str(d.metadata.get("task")) for d in loaded}
        if len(tasks) != 1:
            raise MbbenchError(f"--measure-tolerance takes datasets of one task, got {tasks}")
        measured = [fingerprint.measure_tolerance(d, splits=args.splits) for d in loaded]
        for dataset, m in zip(datasets, measured, strict=True):
            print(f"{dataset}: largest split-half z {m['max_z']:.2f} over {m['splits']} splits "
                  f"(median {m['median_max_z']:.2f})")
        tolerance = fingerprint.record_tolerance(tasks.pop(), datasets, measured)
        print(f"tolerance {tolerance:.3f} standard errors, written to "
              f"{fingerprint.TOLERANCES_FILE}")
        return
    for dataset_id in args.ids:
        if args.record:
            fp = manifest.record_fingerprint(dataset_id, path)
            print(f"{dataset_id}: fingerprint recorded in {path} "
                  f"({len(fp['labels'])} behaviours)")
        else:
            fp = fingerprint.fingerprint(catalog.load_dataset(dataset_id))
            print(json.dumps(fp, indent=1))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mbbench",
        description="Benchmark for clustering multi-behaviour offline RL datasets.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str, func: Callable[[argparse.Namespace], None], help_text: str):
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        return p

    p = add("datasets", _cmd_datasets, "list local datasets (id, episodes, steps, labels, sha256)")
    p.add_argument("--prefix", default="", help="only ids starting with this")
    p.add_argument("--full-sha", action="store_true", help="print the whole sha256")

    p = add("info", _cmd_info, "summarise one dataset (a local id or a built-in: toy, ...)")
    p.add_argument("id")
    p.add_argument("--verify", action="store_true", help="recompute and check the sha256")
    p.add_argument("--json", action="store_true", help="also print summary and metadata as JSON")

    p = add("import", _cmd_import, "import a D4RL-style .npz (or trusted pickle), or "
            "trifinger-rl-datasets stores, as a dataset")
    p.add_argument("file", nargs="+", help="a .npz; or TriFinger dataset folders (<name>.zarr), "
                                           "one per policy, their order giving the labels")
    p.add_argument("--episode-labels", metavar="FILE",
                   help="with a single TriFinger store: one label per episode (.npy or text, "
                        "one integer per line)")
    p.add_argument("--id", required=True, help="dataset id, e.g. user/hopper/mine-v0")
    p.add_argument("--task", help="task name to record (e.g. hopper)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow reading pickled .npy/.pkl files (runs code from the file!)")

    p = add("export", _cmd_export, "export a dataset to a D4RL-style .npz")
    p.add_argument("id")
    p.add_argument("file")

    p = add("methods", _cmd_methods, "list registered clustering methods: track, params, source")
    p.add_argument("name", nargs="?", help="document this method's hyperparameters")

    p = add("check", _cmd_check, "hold a registered method to the plugin contract (the "
            "conformance checks)")
    p.add_argument("name", help="the method's registered name")

    p = add("run", _cmd_run, "evaluate methods on datasets over seeds; append rows to a store")
    _campaign_options(p, "method name(s), comma-separated")
    p.add_argument("--backend", default="loky", choices=["loky", "ray"],
                   help="joblib backend; ray needs the ray extra")
    p.add_argument("--time-limit", type=float, default=None, help="seconds per run")
    p.add_argument("--reuse-extractions", action="store_true",
                   help="a staged method (behaviour-aware-refined) whose first stage "
                        "(behaviour-aware with the same seed) the store already holds runs "
                        "only its later stage: the same labels, at the later stage's cost")

    p = add("downstream", _cmd_downstream,
            "train offline policies on each method's clusters and on the whole dataset; "
            "append Multi / Uni* / Uni-offline / Oracle Uni* rows to a store")
    _campaign_options(p, "method name(s), comma-separated; 'oracle' for the true behaviours")
    p.add_argument("--algos", default="bc",
                   help=f"{', '.join(ALGORITHMS)}, comma-separated (default bc)")
    p.add_argument("--budget", default="standard",
                   help="smoke, standard (default: 5,000 steps, checkpoints every 1,000, 20 "
                        "final evaluation episodes), long (per algorithm: BC 200k steps, the "
                        "others 50k, at the budget ladder's checkpoints on 20 episodes each) "
                        "or paper (1M steps)")
    p.add_argument("--reuse-policies", action="append", default=[], metavar="RESULTS",
                   help="another results store (e.g. leaderboard/analyses/budget.jsonl, the "
                        "budget ladder's) whose trained policies are taken where they match; "
                        "repeatable")
    p.add_argument("--steps", type=int, help="gradient steps per policy (overrides --budget)")
    p.add_argument("--eval-every", type=int, help="checkpoint interval for the learning curves")
    p.add_argument("--eval-episodes", type=int, help="episodes of each final evaluation")
    p.add_argument("--backend", default="torch", choices=["torch", "d3rlpy"],
                   help="lean torch loops (default) or d3rlpy 2.8.0 (the downstream extra)")
    p.add_argument("--min-share", type=float, default=0.01,
                   help="clusters under this share of the transitions are skipped")
    p.add_argument("--parallel", default="loky", choices=["loky", "ray"],
                   help="how --workers fan out; ray needs the ray extra")

    p = add("analyze", _cmd_analyze,
            "the paper's analyses as figures and CSVs: 'paper' (Table 2, Observation 1, WLLN, "
            "MCS success, t-SNE), 'robustness' (ARI and K as the data gets harder) or "
            "'uni-vs-multi' (appendix A's learning curves)")
    p.add_argument("which", choices=["paper", "robustness", "uni-vs-multi", "budget",
                                         "rebuild"],
                   help="which analyses")
    p.add_argument("--dataset", required=True, help="dataset id(s), comma-separated, or 'all'")
    p.add_argument("--out", default=f"{BOARD_FOLDER}/{ANALYSES_FOLDER}",
                   help="folder for CSVs and figures")
    p.add_argument("--results", nargs="*",
                   help="paper: results files whose stored labels colour the t-SNE panels "
                        "(no value: leaderboard/results/*); robustness: the store for its rows "
                        "(default OUT/robustness.jsonl); uni-vs-multi: the store whose policies "
                        "it reuses, e.g. a downstream run's (default OUT/policies.jsonl)")
    p.add_argument("--actions-per-behaviour", type=int, default=5000,
                   help="sampled actions per behaviour for Table 2 (paper: 5,000)")
    p.add_argument("--pair-actions", type=int, default=2000,
                   help="sampled actions per behaviour for Observation 1's distances")
    p.add_argument("--runs", type=int, default=100, help="MCS searches per g")
    p.add_argument("--z", type=int, default=20_000, help="subsets per MCS search")
    p.add_argument("--update", action="store_true",
                   help="paper: redo only the given datasets' tasks and keep the other tasks' "
                        "rows already in OUT (one task whose dataset got a new version)")
    p.add_argument("--method", help="robustness: method name(s), comma-separated")
    p.add_argument("--sweeps", default="all",
                   help="robustness: imbalance, noise, size, length, behaviours, transitions")
    p.add_argument("--algos", default=None,
                   help="uni-vs-multi (default bc,iql), budget (default all): algorithms, "
                        "comma-separated")
    p.add_argument("--steps", default=None, metavar="ALGO=N,...",
                   help="budget: largest budget per algorithm (default bc=200000, others 50000)")
    p.add_argument("--board-results", nargs="*",
                   help="rebuild: the board's results files (default leaderboard/results/*)")
    p.add_argument("--no-train", action="store_true",
                   help="budget: only write the outputs of the policies finished so far")
    p.add_argument("--episodes", type=int, default=20,
                   help="budget: evaluation episodes at every checkpoint (default 20)")
    p.add_argument("--seeds", type=int, default=1, help="robustness, uni-vs-multi, budget: seeds")
    p.add_argument("--budget", default="standard", help="uni-vs-multi: smoke, standard, paper")
    p.add_argument("--workers", type=int, default=1,
                   help="robustness, uni-vs-multi, budget: workers")
    p.add_argument("--max-memory", type=float, default=None, metavar="GB",
                   help="robustness: a point whose method's resident memory passes GB is a "
                        "failed row (the sweep goes on)")

    p = add("rescore", _cmd_rescore,
            "recompute every row's scores from its stored labels (no clustering)")
    p.add_argument("--results", nargs="*", help="results files (default leaderboard/results/*)")
    p.add_argument("--write", action="store_true",
                   help="rewrite rows whose recomputed scores differ (default: only report)")

    p = add("leaderboard", _cmd_leaderboard, "render the markdown leaderboard from results")
    p.add_argument("--results", nargs="*", help="results files (default leaderboard/results/*)")
    p.add_argument("--out", default=BOARD_FOLDER, help="folder for README.md and the figure")
    p.add_argument("--print", action="store_true", help="also print the markdown")
    p.add_argument("--note", help="a sentence shown at the top of the page")
    p.add_argument("--manifest", help="datasets manifest whose current versions decide which "
                                      "rows are stale (default zoo/datasets.json if present; "
                                      "'none' to skip)")

    p = add("generate", _cmd_generate,
            "train behaviour policies, select tiers, collect rollouts, build the datasets")
    p.add_argument("task", help="task name(s), comma-separated (hopper, door, ...), or 'all'")
    p.add_argument("--preset", default="smoke",
                   help="smoke (default), standard, paper, fresh, or pair (TriFinger's two "
                        "behaviours)")
    p.add_argument("--stage", default="all", help="train, select, collect, mix or all (default)")
    p.add_argument("--workers", type=int, default=1, help="parallel seeds / behaviours")
    p.add_argument("--backend", default="loky", choices=["loky", "ray"],
                   help="joblib backend; ray needs the ray extra")
    p.add_argument("--from-zoo", metavar="DIR",
                   help="skip train and select: collect from the policies of this zoo")
    p.add_argument("--export-zoo", metavar="DIR",
                   help="after select, copy the chosen policies into this zoo folder")
    p.add_argument("--record-rebuild", action="store_true",
                   help="with --from-zoo: record datasets whose bytes match no published "
                        "version in the zoo's datasets.json as this machine's rebuilds of the "
                        "current versions (the board keeps measuring those), and datasets "
                        "never published (the fresh suite) as their first versions")
    p.add_argument("--workdir", help="work files (default runs/generate or $MBBENCH_WORKDIR)")
    p.add_argument("--max-memory", type=float, default=None, metavar="GB",
                   help="stop a job whose worker's resident memory passes GB")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = add("adopt-rebuild", _cmd_adopt_rebuild,
            "make published rebuilds the versions the board measures (for versions no machine "
            "at hand builds): each supersedes the version it rebuilt")
    p.add_argument("ids", help="rebuild ids, comma-separated")
    p.add_argument("--manifest", default="zoo/datasets.json",
                   help="manifest to change (default zoo/datasets.json)")

    p = add("verify", _cmd_verify, "check local datasets against a datasets.json manifest")
    p.add_argument("ids", nargs="*", help="dataset ids (default: every one in the manifest)")
    p.add_argument("--manifest", help="manifest file (default <datasets root>/datasets.json; "
                                      "the committed standard one is zoo/datasets.json)")

    p = add("fingerprint", _cmd_fingerprint, "a dataset's fingerprint (per-behaviour returns, "
            "lengths, state and action moments), recorded in the manifest or measured for "
            "its tolerance")
    p.add_argument("ids", nargs="+", help="dataset ids")
    p.add_argument("--record", action="store_true",
                   help="write it into the manifest entry (the local bytes must be the entry's)")
    p.add_argument("--manifest", help="manifest to record in (default zoo/datasets.json)")
    p.add_argument("--measure-tolerance", action="store_true",
                   help="measure the task's tolerance from random halves of each behaviour's "
                        "episodes (datasets of one task) and write it to "
                        "zoo/fingerprint-tolerances.json")
    p.add_argument("--splits", type=int, default=50, help="random splits per dataset")

    p = add("demo", _cmd_demo, "regenerate a reduced Hopper from the zoo, run every method on "
                               "it, print the board beside the paper's numbers")
    p.add_argument("--toy", action="store_true",
                   help="the toy-only demo instead (3 built-in toy datasets, 2 seeds)")
    p.add_argument("--method", help="only these methods, comma-separated (default: every "
                                    "registered one)")
    p.add_argument("--episodes", type=int, default=20, help="episodes per behaviour policy")
    p.add_argument("--seeds", type=int, default=None, help="seeds (default 1; toy 2)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--zoo", default="zoo", help="policy zoo to collect from")
    p.add_argument("--out", default="runs/demo", help="folder for results and leaderboard")
    return parser


def _campaign_options(p: argparse.ArgumentParser, method_help: str) -> None:
    """The options `run` and `downstream` share: what to run, where rows go, how to fan out."""
    p.add_argument("--method", required=True, help=method_help)
    p.add_argument("--dataset", required=True,
                   help="dataset id(s), comma-separated, built-in names (toy, toy-noisy, ...) "
                        "or 'all' (every local mbbench dataset)")
    p.add_argument("--seeds", type=int, default=1, help="number of seeds (default 1)")
    p.add_argument("--first-seed", type=int, default=0, help="seeds run from this one")
    p.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="hyperparameter for every method that has KEY; METHOD:KEY=VALUE for one")
    p.add_argument("--results", default="runs/results.jsonl", help="results store (JSON lines)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--max-memory", type=float, default=None, metavar="GB",
                   help="stop a job whose worker's resident memory passes GB (a failed row); "
                        "runs every job in a worker process")
    p.add_argument("--force", action="store_true", help="recompute rows already in the store")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # so SIGTERM unwinds like Ctrl-C: workers stopped, files closed


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _interrupt)
    try:
        args.func(args)
    except MbbenchError as exc:
        print(f"mbbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"mbbench {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
