"""--backend ray on a local Ray with 2 CPUs: same rows as loky, generation fans out, a killed
Ray worker is a failed row."""

import os
import signal

import pytest

from mbbench.evaluation.clustering import run_clustering
from mbbench.methods import ClusteringMethod

ray = pytest.importorskip("ray")
# one worker under pytest-xdist: one local Ray for the module, not one per worker
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    # Ray's workers import this module by name to unpickle its test methods.
    here = os.path.dirname(os.path.abspath(__file__))
    paths = [here, os.path.dirname(here), os.environ.get("PYTHONPATH", "")]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(filter(None, paths))}})
    yield
    ray.shutdown()


class KillsRayWorker(ClusteringMethod):
    name = "kills-ray-worker"

    def fit_predict(self, data, n_clusters=None, seed=0):
        os.kill(os.getpid(), signal.SIGKILL)


def _scores(rows):
    return {(r.method, r.dataset, r.seed): (r.ari, r.k_estimated, r.labels_sha256) for r in rows}


def test_ray_gives_the_same_rows_as_loky(tmp_path):
    methods, datasets = ["kmeans-taat", "gmm-bic-taat", "kmeans-actions"], ["toy", "toy-noisy"]
    on_ray = run_clustering(methods, datasets, [0, 1], results=tmp_path / "ray.jsonl",
                           backend="ray", progress=False)
    on_loky = run_clustering(methods, datasets, [0, 1], results=tmp_path / "loky.jsonl",
                            workers=2, progress=False)
    assert all(r.ok for r in on_ray) and len(on_ray) == 12
    assert _scores(on_ray) == _scores(on_loky)


def test_a_killed_ray_worker_is_a_failed_row(tmp_path):
    rows = run_clustering([KillsRayWorker, "kmeans-taat"], ["toy"], [0], results=None,
                         backend="ray", progress=False)
    by_method = {r.method: r for r in rows}
    assert by_method["kills-ray-worker"].status == "failed"
    assert "Ray worker died" in by_method["kills-ray-worker"].error
    assert by_method["kmeans-taat"].ok


def test_a_generate_stage_fans_out_through_ray(tmp_path, override_recipe):
    from mbbench.generate.pipeline import Generation, generate
    from mbbench.generate.train import read_progress

    # two seeds' jobs instead of six (the workers train them with the smoke recipe itself)
    override_recipe("hopper", "smoke", n_seeds=2)
    generate(Generation(["hopper"], "smoke", stage="train", backend="ray", workdir=tmp_path,
                        progress=False), report=lambda _: None)
    seeds = sorted((tmp_path / "smoke" / "hopper" / "train").glob("seed-*"))
    assert len(seeds) == 2 and all(read_progress(s)["done"] for s in seeds)
