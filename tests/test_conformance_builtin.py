"""Every built-in method passes the conformance suite.

The paper's method and the two methods that end with the refinement are checked at a short
training setting: the contract (shapes, determinism, read-only data, tiny datasets, the
evaluator) does not depend on how long the member networks train, and at the defaults these
checks alone took about 4 minutes of the suite. Their defaults are exercised by
tests/test_behaviour_aware.py, tests/test_refined.py and tests/test_pg_kmeans_refined.py.
"""

import pytest

from mbbench.conformance import parametrize_with_checks
from mbbench.methods.registry import BUILTIN_METHODS, get_method

QUICK_EXTRACTION = {"train_steps": 100, "warm_steps": 30, "n_members": 3}
QUICK_REFINEMENT = {"refine_rounds": 2, "refine_pg_rounds": 2, "refine_steps": 50,
                    "refine_test_steps": 100}
QUICK = {
    "behaviour-aware": QUICK_EXTRACTION,
    "behaviour-aware-refined": {**QUICK_EXTRACTION, **QUICK_REFINEMENT},
    "pg-kmeans-refined": QUICK_REFINEMENT,
}


@parametrize_with_checks([name for name in BUILTIN_METHODS if name not in QUICK])
def test_builtin_method(method, check):
    check(method)


@pytest.mark.slow  # even briefly trained, a few seconds per check
@parametrize_with_checks([get_method(name)(**settings) for name, settings in QUICK.items()])
def test_builtin_trained_method(method, check):
    check(method)
