"""Every built-in method passes the conformance suite (the plugin parametrizes method_name
over all registered methods when no --mbbench-method is given)."""

from mbbench.conformance.test_contract import *  # noqa: F403
