import subprocess
import sys

import numpy as np

from mbbench import storage
from mbbench.cli import main


def tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")) if root.exists() else []


def test_info_on_builtin_toy(capsys):
    assert main(["info", "toy"]) == 0
    out = capsys.readouterr().out
    assert "mbbench/toy/default-mixed-v0" in out
    assert "transitions" in out and "expert" in out


def test_info_reports_each_labels_collected_return(capsys):
    from mbbench import catalog

    assert main(["info", "toy"]) == 0
    rows = capsys.readouterr().out.split("behaviours:")[1].splitlines()[2:]
    collected = {int(r.split()[0]): float(r.split()[4]) for r in rows if r.strip()}
    toy = catalog.load_dataset("toy")
    returns, labels = toy.episode_returns, toy.labels
    assert collected == {k: round(float(returns[labels == k].mean()), 1)
                         for k in np.unique(labels)}


def test_import_export_datasets(tmp_path, capsys, small_toy):
    from mbbench import d4rl_io

    src = d4rl_io.write_npz(small_toy, tmp_path / "mine.npz")
    assert main(["import", str(src), "--id", "user/toy/mine-v0"]) == 0
    assert main(["datasets"]) == 0
    out = capsys.readouterr().out
    assert "user/toy/mine-v0" in out and small_toy.sha256()[:12] in out
    assert main(["export", "user/toy/mine-v0", str(tmp_path / "back.npz")]) == 0
    assert d4rl_io.read_d4rl_file(tmp_path / "back.npz").sha256() == small_toy.sha256()


def test_malformed_import_is_one_line_and_changes_nothing(tmp_path, capsys, small_toy,
                                                          datasets_root):
    storage.save_dataset(small_toy, "user/toy/existing-v0")
    before = tree(datasets_root)
    bad = tmp_path / "bad.npz"
    np.savez(bad, observations=np.zeros((4, 2)), actions=np.zeros((3, 1)), rewards=np.zeros(4),
             terminals=np.zeros(4))
    assert main(["import", str(bad), "--id", "user/toy/existing-v0", "--overwrite"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "field 'actions' has 3 rows" in err and str(bad) in err
    assert tree(datasets_root) == before


def test_console_script_error_has_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mbbench.cli", "info", "no/such-v0"],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "unknown dataset 'no/such-v0'" in proc.stderr
