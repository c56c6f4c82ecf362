"""The opt-in pytest plugin (``pytest -p mbbench.evaluation.pytest_plugin ...``, or
``pytest_plugins = ["mbbench.evaluation.pytest_plugin"]`` in a root conftest.py): benchmark
cases and the conformance module. It is not an entry point, so it loads into no pytest run
that did not ask for it.

* ``--pyargs mbbench.conformance [--mbbench-method NAME]`` holds methods to the plugin
  contract (every registered method when no name is given).
* ``--mbbench-method NAME --mbbench-dataset ID [--mbbench-seeds N]`` runs one test per
  (method, dataset, seed) that evaluates the method and appends its row to the results store
  (``--mbbench-results``, default ``runs/results.jsonl``); a failed row fails its test with the
  reason.
"""

from __future__ import annotations

from pathlib import Path

import pytest

CASES_MODULE = Path(__file__).with_name("cases.py")


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("mbbench", "mbbench clustering benchmark")
    group.addoption("--mbbench-method", action="append", default=[], metavar="NAME",
                    help="method(s) to check or benchmark; repeat or comma-separate")
    group.addoption("--mbbench-dataset", action="append", default=[], metavar="ID",
                    help="dataset(s) to benchmark on (ids, built-in names, or 'all')")
    group.addoption("--mbbench-seeds", type=int, default=1, help="seeds per benchmark case")
    group.addoption("--mbbench-results", default="runs/results.jsonl",
                    help="results store that benchmark cases append to")
    group.addoption("--mbbench-param", action="append", default=[], metavar="KEY=VALUE",
                    help="hyperparameters for the benchmarked methods")
    group.addoption("--mbbench-time-limit", type=float, default=None,
                    help="seconds per benchmark case")


def _split(values: list[str]) -> list[str]:
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "mbbench_case: a benchmark case that records a result")
    if not _split(config.getoption("--mbbench-dataset")):
        return
    if config.args_source == pytest.Config.ArgsSource.ARGS:
        config.args.append(str(CASES_MODULE))
    else:  # no paths given: run only the benchmark cases, not whatever testpaths holds
        config.args[:] = [str(CASES_MODULE)]


def method_names(config: pytest.Config) -> list[str]:
    from mbbench.methods.registry import available_methods

    names = _split(config.getoption("--mbbench-method"))
    return names or list(available_methods())


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    config = metafunc.config
    if "method_name" in metafunc.fixturenames:
        metafunc.parametrize("method_name", method_names(config))
    if "mbbench_case" in metafunc.fixturenames:
        from mbbench.catalog import resolve_many

        datasets = resolve_many(",".join(_split(config.getoption("--mbbench-dataset"))))
        seeds = range(config.getoption("--mbbench-seeds"))
        cases = [(m, d, s) for m in method_names(config) for d in datasets for s in seeds]
        metafunc.parametrize("mbbench_case", cases, ids=[f"{m}-{d}-s{s}" for m, d, s in cases])
