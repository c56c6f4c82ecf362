"""The behaviour-aware method end to end on the toy task (section 5 as a whole)."""

import json
import re

import numpy as np
import pytest

from mbbench.evaluation.evaluate import evaluate
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import make_method

GRADED = ToyConfig(pair_closeness=0.8, separation=0.3)


@pytest.mark.slow
@pytest.mark.parametrize("graded", [False, True], ids=["lattice", "graded-pairs"])
def test_finds_six_graded_behaviours(toy, graded):
    data = make_toy_dataset(GRADED) if graded else toy
    row = evaluate("behaviour-aware", data, seed=0)
    assert row.status == "ok", row.error
    assert row.k_estimated == 6
    assert row.ari >= 0.95


@pytest.mark.slow
@pytest.mark.parametrize("n_behaviours", [1, 2])
def test_finds_one_or_two_behaviours(n_behaviours):
    data = make_toy_dataset(ToyConfig(n_behaviours=n_behaviours, seed=5))
    row = evaluate("behaviour-aware", data, seed=0)
    assert row.k_estimated == n_behaviours
    assert row.ari == pytest.approx(1.0)


@pytest.mark.slow
def test_deterministic_given_seed():
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=30, seed=7))
    method = make_method("behaviour-aware", {"train_steps": 100, "warm_steps": 30})
    np.testing.assert_array_equal(method.fit_predict(data, seed=4),
                                  method.fit_predict(data, seed=4))


@pytest.mark.slow
def test_every_trajectory_gets_a_label_and_diagnostics_explain_k(tmp_path):
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=30, seed=8))
    labels = make_method("behaviour-aware", {"diagnostics": str(tmp_path), "train_steps": 100,
                                             "warm_steps": 30, "n_members": 3}).fit_predict(data)
    assert labels.shape == (data.n_episodes,) and labels.min() == 0
    trace = json.loads((tmp_path / "trace.json").read_text())
    assert trace["k"] == len(trace["clusters"]) == np.unique(labels).size
    assert trace["clusters"][-1]["last"] is True
    assert all(c["rounds"] for c in trace["clusters"])
    for cluster in trace["clusters"]:
        assert (tmp_path / f"cluster-{cluster['cluster']}.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
@pytest.mark.parametrize("params", [{"threshold": "poly"}, {"feature": "geomean"},
                                    {"feature": "std-l1", "valley": "deepest"}])
def test_public_code_options_run(params):
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=30, seed=9))
    row = evaluate("behaviour-aware", data, params=params)
    assert row.status == "ok", row.error
    assert row.ari > 0.9


def test_bad_options_fail_with_a_reason_before_any_work(monkeypatch):
    from mbbench.methods.behaviour_aware import method

    def no_work(*args, **kwargs):
        raise AssertionError("the seed search ran before the parameters were checked")

    monkeypatch.setattr(method, "seed_set", no_work)
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=10))
    cases = {"feature": ("median", "feature must be one of 'mean', 'geomean', 'std-l1'"),
             "threshold": ("otsu", "threshold must be one of 'kde', 'poly', got 'otsu'"),
             "valley": ("leftmost", "valley must be one of"),
             "g2_share": (1.5, r"g2_share must be a number in \(0, 1\]"),
             "block_steps": (0, r"block_steps must be an int in \[1, inf\]"),
             "warm_start": ("yes", "warm_start must be a bool"),
             "mixed_share": (0.0, "must not all be 0")}
    for name, (value, message) in cases.items():
        extra = {"half_random_share": 0.0, "random_share": 0.0} if name == "mixed_share" else {}
        row = evaluate("behaviour-aware", data, params={name: value, **extra})
        assert row.status == "failed" and re.search(message, row.error), (name, row.error)
        assert row.error.startswith("bad hyperparameters: behaviour-aware:")


def test_a_direct_call_checks_the_hyperparameters_too(monkeypatch):
    """The base class wraps every fit_predict, so a method called without the evaluator (a
    notebook, a test) fails on a bad value before any work, naming it."""
    from mbbench.errors import MbbenchError
    from mbbench.methods.behaviour_aware import method

    monkeypatch.setattr(method, "seed_set", lambda *a, **k: pytest.fail("work before checks"))
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=10))
    for name in ("behaviour-aware", "behaviour-aware-refined", "kmeans-taat"):
        with pytest.raises(MbbenchError, match="feature must be one of"):
            make_method(name, {"feature": "median"}).fit_predict(data, n_clusters=2)
