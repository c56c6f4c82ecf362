"""Every built-in method passes the conformance suite."""

from mbbench.conformance import parametrize_with_checks
from mbbench.methods.registry import BUILTIN_METHODS


@parametrize_with_checks(list(BUILTIN_METHODS))
def test_builtin_method(method, check):
    check(method)
