"""What a result row records about the software that produced it."""

from __future__ import annotations

import functools
import platform
import subprocess
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGES = ("mbbench", "numpy", "scipy", "scikit-learn", "torch", "minari")
#: The simulator and training stack, recorded with every generated dataset.
GENERATOR_PACKAGES = ("mbbench", "numpy", "torch", "mujoco", "gymnasium", "gymnasium-robotics",
                      "stable-baselines3", "minari")
#: What decides a downstream row: the learners and the simulators that evaluate them.
DOWNSTREAM_PACKAGES = PACKAGES + ("mujoco", "gymnasium", "gymnasium-robotics", "d3rlpy")


def row_provenance(packages: tuple[str, ...] = PACKAGES) -> dict[str, object]:
    """The ``versions``, ``git_commit`` and ``timestamp`` fields of a result row."""
    return {"versions": package_versions(packages), "git_commit": git_commit(),
            "timestamp": datetime.now(UTC).isoformat(timespec="seconds")}


@functools.cache
def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    versions = {}
    for name in packages:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "not installed"
    return versions


@functools.cache
def machine() -> dict[str, str]:
    """The CPU a dataset was rolled out on, as torch's kernels see it. Rollouts are chaotic:
    torch's kernel sets (AVX2, AVX512, default) round the policies' actions differently in the
    last bit and the episodes drift apart (``ATEN_CPU_CAPABILITY=default`` on an AVX2 machine
    gives other bytes), so a rebuild can only match where ``torch_cpu_capability`` does."""
    import torch  # here, not at import: result rows need no torch

    model = next((line.split(":", 1)[1].strip() for line in _cpuinfo().splitlines()
                  if line.startswith("model name")), platform.machine())
    return {"cpu": model, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability()}


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


@functools.cache
def git_commit() -> str | None:
    """The commit of the mbbench checkout in use (None when not run from a git checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None
