"""The old ``gym`` package, imported once with its notice muted.

d3rlpy 2.8.0 requires ``gym`` 0.26 beside Gymnasium, and stable-baselines3 imports it whenever
it is installed (``vec_env/patch_gym.py``); gym's import then prints a four-line "unmaintained
since 2022" notice to stderr, which opened every ``mbbench generate`` log. Nothing in mbbench
uses gym. Importing it here first, with stderr muted, leaves the notice out and changes nothing
else (Python imports a module once).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io


def import_quietly() -> None:
    """Import ``gym`` with stderr muted, if it is installed (idempotent)."""
    if importlib.util.find_spec("gym") is None:
        return
    with contextlib.redirect_stderr(io.StringIO()):
        import gym  # noqa: F401
