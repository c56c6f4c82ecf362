"""The conformance suite: ``pytest --pyargs mbbench.conformance --mbbench-method NAME``.

Plays the part of scikit-learn's ``check_estimator`` for clustering methods: every method,
ours and users', is held to the same contract. Without ``--mbbench-method`` it checks every
registered method.
"""
