"""The import graph is a checked contract (import-linter, configured in pyproject.toml)."""

import subprocess
import sys
from pathlib import Path

import pytest
from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


@pytest.mark.slow
def test_import_mbbench_stays_light():
    code = ("import sys, mbbench; heavy = [m for m in ('torch', 'sklearn', 'gymnasium', 'minari',"
            " 'mbbench.evaluation.evaluate', 'mbbench.storage') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    code = "import mbbench; print(mbbench.evaluate.__module__, mbbench.load_dataset.__module__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["mbbench.evaluation.evaluate", "mbbench.catalog"]


@pytest.mark.slow
def test_generation_imports_the_old_gym_without_its_notice():
    """stable-baselines3 imports the old gym (d3rlpy needs it installed), whose import prints
    a four-line notice; mbbench.generate imports it first, muted."""
    out = subprocess.run([sys.executable, "-c", "import mbbench.generate.train, gym"],
                         capture_output=True, text=True, check=True)
    assert "unmaintained" not in out.stderr, out.stderr
