"""Benchmark cases collected by the mbbench pytest plugin when ``--mbbench-dataset`` is given."""

from __future__ import annotations

import pytest

from mbbench.evaluation.clustering import run_clustering, split_params
from mbbench.methods.base import parse_param_list
from mbbench.methods.registry import get_method


@pytest.mark.mbbench_case
def test_benchmark_case(mbbench_case, request):
    method, dataset, seed = mbbench_case
    config = request.config
    params = split_params([get_method(method)],
                          parse_param_list(config.getoption("--mbbench-param")))
    (row,) = run_clustering([method], [dataset], [seed], params,
                           results=config.getoption("--mbbench-results"),
                           time_limit=config.getoption("--mbbench-time-limit"), progress=False)
    assert row.status == "ok", row.error
    print(f"{method} on {dataset} seed {seed}: ARI {row.ari:.3f}, "
          f"K {row.k_estimated}/{row.k_true}, {row.time_s:.2f} s")
