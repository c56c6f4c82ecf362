import re

import pytest

from mbbench.board.page import load_rows, render_markdown
from mbbench.cli import main
from mbbench.errors import MbbenchError
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.rows import ResultRow
from mbbench.methods import get_method, make_method

#: what a real kmeans-taat row records: its label-shaping hyperparameters
KMEANS_TAAT_PARAMS = make_method("kmeans-taat").identity_params()[0]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    path = tmp_path_factory.mktemp("lb") / "results.jsonl"
    run_clustering(["kmeans-taat", "kmeans-actions", "gmm-bic-taat"], ["toy", "toy-noisy"],
                  [0, 1], results=path, progress=False)

    from mbbench.methods import ClusteringMethod

    class Broken(ClusteringMethod):
        name = "lb-broken"

        def fit_predict(self, data, n_clusters=None, seed=0):
            raise ValueError("bad | pipe")

    run_clustering([Broken], ["toy"], results=path, progress=False)
    return path


def test_markdown_structure(results):
    text = render_markdown(load_rows([results]))
    headings = re.findall(r"^## (.+)$", text, flags=re.M)
    assert headings == ["ARI: mixed", "ARI: noisy", "Estimated number of clusters", "Runtime",
                        "Beside the paper (Table 1)", "Failed runs"]
    mixed = text.split("## ARI: mixed")[1].split("##")[0]
    header = next(line for line in mixed.splitlines() if line.startswith("| dataset"))
    assert header == "| dataset | kmeans-actions † | kmeans-taat † | gmm-bic-taat |"
    row = next(line for line in mixed.splitlines() if line.startswith("| toy (default)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == 4 and re.fullmatch(r"1\.000 ± 0\.000", cells[2])
    paper = text.split("## Beside the paper (Table 1)")[1].split("##")[0]
    assert "| hopper | 0.036 / — |" in paper
    assert "bad \\| pipe" in text


def test_every_table_row_has_the_header_width(results):
    text = render_markdown(load_rows([results]))
    for block in text.split("\n\n"):
        lines = [line for line in block.splitlines() if line.startswith("|")]
        if lines:
            widths = {line.count("|") - line.count("\\|") for line in lines}
            assert len(widths) == 1, block


def test_domain_averages_appear_with_several_datasets(tmp_path):
    rows = []
    for task, domain_value in [("hopper", 0.9), ("walker2d", 0.7), ("door", 0.5)]:
        for seed in (0, 1):
            rows.append(ResultRow(method="kmeans-taat", track="given-k",
                                  params=KMEANS_TAAT_PARAMS,
                                  dataset=f"mbbench/{task}/standard-mixed-v0", task=task,
                                  preset="standard", variant="mixed", seed=seed, status="ok",
                                  ari=domain_value, ari_episode=domain_value, nmi=1.0,
                                  k_estimated=6, k_true=6, time_s=1.0))
    text = render_markdown(rows, figure=None)
    assert "| **locomotion average** | **0.800** |" in text
    assert "| **overall average** | **0.700** |" in text
    assert "**hand average**" not in text  # a single hand dataset needs no average row
    assert "| hopper | 0.036 / — | 0.034 / — | 0.991 / 0.900 |" in text


def test_rows_of_an_older_method_version_are_stale():
    """A row without a hyperparameter the method has now (behaviour-aware-refined before its
    relative line) cannot be told apart from a current-default row; it is listed, not shown."""
    def row(params, ari):
        return ResultRow(method="kmeans-taat", track="given-k", seed=0, status="ok",
                         params=params, dataset="toy", ari=ari, ari_episode=ari, nmi=1.0,
                         k_estimated=6, k_true=6, time_s=1.0)

    older = {k: v for k, v in KMEANS_TAAT_PARAMS.items() if k != "n_init"}
    text = render_markdown([row(KMEANS_TAAT_PARAMS, 0.9), row(older, 0.1)], figure=None)
    assert "0.900" in text and "0.100" not in text.split("## Stale rows")[0]
    assert "| kmeans-taat | older version of the method | 1 |" in text


def test_rows_of_an_older_revision_of_the_method_are_stale(monkeypatch):
    """A row made before the method's ``revision`` went up measured code that no longer runs,
    though its hyperparameters have the current names: listed as stale, not shown."""
    monkeypatch.setattr(get_method("kmeans-taat"), "revision", 2)

    def row(seed, revision, ari):
        return ResultRow(method="kmeans-taat", track="given-k", seed=seed, status="ok",
                         params=KMEANS_TAAT_PARAMS, dataset="toy", ari=ari, ari_episode=ari,
                         nmi=1.0, k_estimated=6, k_true=6, time_s=1.0, method_revision=revision)

    text = render_markdown([row(0, 2, 0.9), row(1, 1, 0.1)], figure=None)
    assert "0.900" in text and "0.100" not in text.split("## Stale rows")[0]
    assert "| kmeans-taat | older version of the method | 1 |" in text

def test_downstream_rows_on_an_older_method_versions_clusters_are_stale():
    """A downstream row trained on the clusters of a method from before a hyperparameter was
    added measured other clusters than the method makes now: stale, like its clustering row."""
    from mbbench.board.page import OLDER_METHOD, stale_reason

    def row(params):
        return ResultRow(method="kmeans-taat", kind="downstream", track="given-k", seed=0,
                         status="ok", params=params, dataset="toy")

    older = {k: v for k, v in KMEANS_TAAT_PARAMS.items() if k != "n_init"}
    assert stale_reason(row(older), {}) == OLDER_METHOD
    assert stale_reason(row(KMEANS_TAAT_PARAMS), {}) is None


def test_cli_leaderboard_writes_markdown_and_figure(results, tmp_path, capsys):
    out = tmp_path / "board"
    assert main(["leaderboard", "--results", str(results), "--out", str(out)]) == 0
    text = (out / "README.md").read_text()
    assert "![ARI per dataset and method](ari.png)" in text
    assert (out / "ari.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_board_links_the_analyses_beside_it(results, tmp_path):
    out = tmp_path / "board"
    assert main(["leaderboard", "--results", str(results), "--out", str(out)]) == 0
    assert "## Analyses" not in (out / "README.md").read_text()  # none written yet
    (out / "analyses").mkdir()
    (out / "analyses" / "README.md").write_text("# analyses\n")
    (out / "analyses" / "uni-vs-multi-hopper.png").write_bytes(b"png")
    (out / "analyses" / "rebuild-check-pen.md").write_text("# rebuild\n")
    assert main(["leaderboard", "--results", str(results), "--out", str(out)]) == 0
    text = (out / "README.md").read_text()
    assert "## Analyses" in text and "](analyses/README.md)" in text
    assert "* [Uni vs multi (appendix A): hopper](analyses/uni-vs-multi-hopper.png)" in text
    assert "* [Rebuild check: pen (the board on a rebuild" in text
    assert "](analyses/rebuild-check-pen.md)" in text


def test_leaderboard_errors(tmp_path):
    with pytest.raises(MbbenchError, match="no such results file"):
        load_rows([tmp_path / "missing.jsonl"])
    with pytest.raises(MbbenchError, match="no clustering result rows"):
        render_markdown([])


def test_rows_on_an_old_dataset_version_are_stale_and_never_averaged():
    def row(sha, ari, seed, version):
        return ResultRow(method="kmeans-taat", track="given-k", seed=seed, status="ok",
                         params=KMEANS_TAAT_PARAMS,
                         dataset=f"mbbench/hopper/standard-mixed-v{version}", task="hopper",
                         preset="standard", variant="mixed", dataset_sha256=sha, ari=ari,
                         ari_episode=ari, nmi=1.0, k_estimated=6, k_true=6, time_s=1.0)

    entries = {
        "mbbench/hopper/standard-mixed-v0": {
            "sha256": "old", "task": "hopper", "preset": "standard", "variant": "mixed",
            "superseded_by": "mbbench/hopper/standard-mixed-v1"},
        "mbbench/hopper/standard-mixed-v1": {
            "sha256": "new", "task": "hopper", "preset": "standard", "variant": "mixed",
            "tiers_met": False,
            "collected_tiers": {"ordered": True, "apart": True, "gaps": [0.2, 0.3]}},
        "mbbench/hopper/standard-mixed-v2": {  # another CPU's build: supersedes nothing
            "sha256": "rebuilt", "task": "hopper", "preset": "standard", "variant": "mixed",
            "rebuild_of": "mbbench/hopper/standard-mixed-v1",
            "built_on": {"cpu": "AMD EPYC", "torch_cpu_capability": "AVX2"}},
    }
    rows = [row("old", 0.1, 0, 0), row("old", 0.1, 1, 0), row("new", 0.9, 0, 1),
            row("new", 0.7, 1, 1)]
    text = render_markdown(rows, figure=None, manifest=entries)
    assert "| hopper (standard) | 0.800 ± 0.100 |" in text  # the v0 rows are not averaged in
    assert "## Stale rows" in text
    assert "| mbbench/hopper/standard-mixed-v0 | older dataset version | 2 |" in text
    datasets = text.split("## Datasets")[1].split("##")[0]
    assert ("| hopper (standard) | v1 | **missed** (see zoo/README.md) | hold, clearly apart "
            "(gaps +0.200, +0.300) | v2 (AVX2) |") in datasets
    assert datasets.count("| hopper (standard) |") == 1
    assert "- **hopper**" not in datasets  # a task without notes gets none
    assert "## Stale rows" not in render_markdown(rows[2:], figure=None, manifest=entries)


def test_the_datasets_section_carries_each_boarded_tasks_notes():
    """Lift's caveat (no behaviour lifts the cube) is printed beside its scores, once."""
    row = ResultRow(method="kmeans-taat", track="given-k", seed=0, status="ok",
                    params=KMEANS_TAAT_PARAMS, dataset="mbbench/trifinger-lift/pair-mixed-v0",
                    task="trifinger-lift", preset="pair", variant="mixed", dataset_sha256="s",
                    ari=1.0, ari_episode=1.0, nmi=1.0, k_estimated=2, k_true=2, time_s=1.0)
    entries = {f"mbbench/trifinger-lift/pair-{variant}-v0": {
        "sha256": "s" if variant == "mixed" else variant, "task": "trifinger-lift",
        "preset": "pair", "variant": variant} for variant in ("mixed", "noisy")}
    datasets = render_markdown([row], figure=None, manifest=entries).split("## Datasets")[1]
    datasets = datasets.split("\n## ")[0]
    assert datasets.count("- **trifinger-lift**:") == 1
    assert "no behaviour lifts the cube" in datasets
    assert "trifinger-push" not in datasets  # only the tasks on the board


def test_fresh_suite_rows_get_their_own_section_and_stay_out_of_the_board(results):
    import dataclasses

    rows = load_rows([results])
    fresh = [dataclasses.replace(r, task="hopper", preset="fresh", variant="mixed",
                                 dataset="mbbench/hopper/fresh-mixed-v0",
                                 dataset_sha256="f" * 64, ari=0.5)
             for r in rows if r.ok and r.method == "kmeans-taat" and r.variant == "mixed"]
    text = render_markdown(rows + fresh)
    board, section = text.split("## Fresh-data suite")
    assert "hopper (fresh)" not in board and "| hopper (fresh) | 0.500 ± 0.000 |" in section
    assert "### ARI: mixed" in section and "### Estimated number of clusters" in section
    assert render_markdown(rows).count("## Fresh-data suite") == 0


def test_every_task_has_a_fresh_recipe_with_other_seeds_noise_and_episodes():
    from mbbench.generate.collect import first_episode_seed
    from mbbench.tasks import FRESH_EPISODES, FRESH_SIGMA, SEED_STRIDE, TASKS

    for task in TASKS.values():
        if "standard" not in task.recipes:
            continue
        # the layout on the board: TriFinger's pair (its six are off the board), else standard
        layout = task.recipe("pair" if "pair" in task.recipes else "standard")
        fresh = task.recipe("fresh")
        assert fresh.exploration_sigma != layout.exploration_sigma
        assert fresh.algorithm == layout.algorithm and fresh.behaviours == layout.behaviours
        if not layout.scripted:  # TriFinger's torques take a noise and count of their own
            assert fresh.exploration_sigma == FRESH_SIGMA
            assert fresh.episodes_per_policy == FRESH_EPISODES
        assert 0 < fresh.episodes_per_policy
        ours = {first_episode_seed(label, fresh.collect_seed, fresh.seed_stride)
                for label in range(6)}
        for built in {"standard", "pair"} & set(task.recipes):
            other = task.recipe(built)
            board = range(first_episode_seed(0, other.collect_seed, other.seed_stride),
                          first_episode_seed(5, other.collect_seed, other.seed_stride)
                          + SEED_STRIDE)
            assert not any(seed in board for seed in ours)  # no episode starts where one did
            assert min(ours) - board[-1] >= 1  # nor within a behaviour's seed range


def test_after_adopting_a_rebuild_the_board_measures_it_and_keeps_the_first_build_apart():
    """Rows on the build it was rebuilt from are another build's rows: current, in their own
    section, averaged with nothing; rows on an older recipe are still stale."""
    def row(sha, ari, version):
        return ResultRow(method="kmeans-taat", track="given-k", seed=0, status="ok",
                         params=KMEANS_TAAT_PARAMS,
                         dataset=f"mbbench/hopper/standard-mixed-v{version}", task="hopper",
                         preset="standard", variant="mixed", dataset_sha256=sha, ari=ari,
                         ari_episode=ari, nmi=1.0, k_estimated=6, k_true=6, time_s=1.0)

    hopper = {"task": "hopper", "preset": "standard", "variant": "mixed"}
    entries = {
        "mbbench/hopper/standard-mixed-v0": {
            "sha256": "old", **hopper, "superseded_by": "mbbench/hopper/standard-mixed-v2"},
        "mbbench/hopper/standard-mixed-v1": {
            "sha256": "first", **hopper, "superseded_by": "mbbench/hopper/standard-mixed-v2"},
        "mbbench/hopper/standard-mixed-v2": {
            "sha256": "adopted", **hopper, "rebuilt_from": "mbbench/hopper/standard-mixed-v1",
            "built_on": {"cpu": "AMD EPYC", "torch_cpu_capability": "AVX2"}},
    }
    text = render_markdown([row("old", 0.1, 0), row("first", 0.5, 1), row("adopted", 0.9, 2)],
                           figure=None, manifest=entries)
    board = text.split("## ARI: mixed")[1].split("##")[0]
    assert "| hopper (standard) | 0.900 |" in board
    apart = text.split("## On other builds")[1].split("\n## ")[0]
    assert "| hopper (standard) | 0.500 |" in apart
    assert "| mbbench/hopper/standard-mixed-v0 | older dataset version | 1 |" in text
    datasets = text.split("## Datasets")[1].split("##")[0]
    assert "| hopper (standard) | v2 | — | not recorded | rebuilt from v1 (?) |" in datasets
