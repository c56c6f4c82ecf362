"""The conformance suite: the contract every clustering method, ours and users', must meet.

Three ways in, one set of checks (:mod:`.checks`):

* ``mbbench check NAME``: every check on a registered method, one line each;
* ``check_method(cls)`` or ``@parametrize_with_checks([cls])`` in your own tests, as
  scikit-learn's ``check_estimator`` and ``parametrize_with_checks``;
* ``pytest -p mbbench.evaluation.pytest_plugin --pyargs mbbench.conformance
  [--mbbench-method NAME]`` with the opt-in pytest plugin (every registered method without
  the option).
"""

from mbbench.conformance.checks import CHECKS, check_method, method_checks, parametrize_with_checks

__all__ = ["CHECKS", "check_method", "method_checks", "parametrize_with_checks"]
