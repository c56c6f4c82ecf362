import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mbbench.errors import MbbenchError
from mbbench.methods import ClusteringMethod, available_methods, register_method, registry
from mbbench.methods.base import coerce_params


def test_register_decorator_and_name_clash():
    @register_method
    class Tmp(ClusteringMethod):
        name = "tmp-test-method"

        def fit_predict(self, data, n_clusters=None, seed=0):
            return np.zeros(data.n_episodes, dtype=int)

    assert available_methods()["tmp-test-method"] is Tmp
    with pytest.raises(MbbenchError, match="is taken by"):
        @register_method
        class Other(ClusteringMethod):
            name = "kmeans-taat"

    with pytest.raises(MbbenchError, match="has no `name`"):
        register_method(type("NoName", (ClusteringMethod,), {}))


def test_entry_point_methods_are_discovered(monkeypatch):
    class FromPlugin(ClusteringMethod):
        name = "ep-method"

        def fit_predict(self, data, n_clusters=None, seed=0):
            return np.zeros(data.n_episodes, dtype=int)

    class FakeEntryPoint:
        name, value, dist = "ep-method", "other_pkg.mod:FromPlugin", None

        def load(self):
            return FromPlugin

    class BrokenEntryPoint:
        name, value, dist = "ep-broken", "other_pkg.mod:Nope", None

        def load(self):
            raise ImportError("no module other_pkg")

    monkeypatch.setattr(registry, "entry_points",
                        lambda group: [FakeEntryPoint(), BrokenEntryPoint()])
    registry.rediscover()
    assert "ep-method" in available_methods()
    rows = {r["name"]: r for r in registry.describe_methods()}
    assert rows["ep-method"]["source"] == "entry point other_pkg.mod:FromPlugin"
    assert "no module other_pkg" in registry.broken_plugins()["ep-broken"]
    assert "ep-broken" not in available_methods()


def test_coerce_params_types():
    cls = available_methods()["dbscan-taat"]
    typed = coerce_params(cls, {"eps_max": "1.5", "n_eps": "5", "standardise": "true"})
    assert typed == {"eps_max": 1.5, "n_eps": 5, "standardise": True}
    with pytest.raises(MbbenchError, match="expected a bool"):
        coerce_params(cls, {"standardise": "maybe"})
    hd = available_methods()["hdbscan-taat"]
    assert coerce_params(hd, {"min_samples": "4"}) == {"min_samples": 4}
    assert coerce_params(hd, {"min_samples": "none"}) == {"min_samples": None}


def _pytest(args, cwd):
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider",
                           "-p", "mbbench.evaluation.pytest_plugin", *args],
                          capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_conformance_suite_passes_a_good_method_and_fails_a_bad_one(tmp_path):
    (tmp_path / "conftest.py").write_text(textwrap.dedent("""
        import numpy as np
        from mbbench.methods import ClusteringMethod, register_method

        @register_method
        class Unseeded(ClusteringMethod):
            name = "unseeded-random"

            def fit_predict(self, data, n_clusters=None, seed=0):
                return np.random.default_rng().integers(0, 3, data.n_episodes)
    """))
    good = _pytest(["--pyargs", "mbbench.conformance", "--mbbench-method", "kmeans-taat", "-q"],
                   tmp_path)
    assert good.returncode == 0, good.stdout[-2000:]
    bad = _pytest(["--pyargs", "mbbench.conformance", "--mbbench-method", "unseeded-random",
                   "-q", "-rf"], tmp_path)
    assert bad.returncode == 1
    assert "FAILED" in bad.stdout
    failed = [line for line in bad.stdout.splitlines() if line.startswith("FAILED")]
    assert failed and all("unseeded-random" in line for line in failed)
    assert any("deterministic_under_a_seed" in line for line in failed)


@pytest.mark.slow
def test_benchmark_cases_record_results(tmp_path):
    results = tmp_path / "cases.jsonl"
    proc = _pytest(["--mbbench-method", "kmeans-taat", "--mbbench-dataset", "toy,toy-noisy",
                    "--mbbench-seeds", "2", "--mbbench-results", str(results), "-q"], tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "4 passed" in proc.stdout
    assert len(results.read_text().splitlines()) == 4


def test_a_check_given_an_instance_runs_with_its_settings():
    """Conformance checks take an instance as scikit-learn's do: every run uses its settings."""
    from mbbench.conformance.checks import check_deterministic_under_a_seed
    from mbbench.methods.constraints import OfType

    class MaybeUnseeded(ClusteringMethod):
        name = "maybe-unseeded"
        parameter_constraints = {"seeded": [OfType(bool)]}

        def __init__(self, seeded: bool = True):
            self.seeded = seeded

        def fit_predict(self, data, n_clusters=None, seed=0):
            rng = np.random.default_rng(seed if self.seeded else None)
            return rng.integers(0, 3, data.n_episodes)

    check_deterministic_under_a_seed(MaybeUnseeded)  # the default: seeded
    with pytest.raises(AssertionError, match="different labels"):
        check_deterministic_under_a_seed(MaybeUnseeded(seeded=False))
