"""The checks of :mod:`mbbench.conformance.checks` as a pytest module, for the opt-in plugin:
``pytest -p mbbench.evaluation.pytest_plugin --pyargs mbbench.conformance --mbbench-method
NAME`` (the plugin parametrizes ``method_name``: every registered method without the option).
"""

from __future__ import annotations

import pytest

from mbbench.conformance.checks import CHECKS


@pytest.mark.parametrize("check", CHECKS, ids=[c.__name__.removeprefix("check_") for c in CHECKS])
def test_contract(method_name, check):
    check(method_name)
