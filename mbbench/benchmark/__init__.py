"""Evaluation: metrics, the evaluator, the fan-out runner, the results store, the pytest plugin."""
