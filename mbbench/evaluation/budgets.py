"""Training budgets of downstream policies: how long each trains and where it is evaluated.

Two kinds, one setting each for every task and clustering method:

* a **fixed** budget (:data:`BUDGETS`: ``smoke``, ``standard``, ``paper``): the same gradient
  steps for every algorithm, a checkpoint every ``eval_every`` steps;
* the **long** budget (:data:`LONG`): each algorithm's own gradient steps
  (:data:`LONG_STEPS`), chosen from the budget ladder (``mbbench analyze budget``), evaluated
  at the ladder's log-spaced checkpoints (:data:`LADDER_STEPS`) on :data:`LADDER_EPISODES`
  episodes each. Its specs are the ladder's own, so a ladder policy (Multi, or a true
  behaviour) is the very policy a long downstream row needs on the same dataset and seed, and
  the campaign can take it from the ladder's store instead of training it again.
"""

from __future__ import annotations

from mbbench.errors import MbbenchError
from mbbench.offline_rl.policy import TrainingSpec

#: Gradient steps, checkpoints and evaluation episodes per fixed budget. ``standard`` is sized
#: for a quick board on 2 cores; the paper does not state its budget, so ``paper`` takes the
#: D4RL convention of 1M steps.
BUDGETS: dict[str, dict[str, int]] = {
    "smoke": {"steps": 200, "eval_every": 100, "eval_episodes": 4, "curve_episodes": 2},
    "standard": {"steps": 5_000, "eval_every": 1_000, "eval_episodes": 20,
                 "curve_episodes": 10},
    "paper": {"steps": 1_000_000, "eval_every": 50_000, "eval_episodes": 20,
              "curve_episodes": 10},
}
#: The budget with one number of steps per algorithm.
LONG = "long"
#: Checkpoints of the ladder and of the long budget: a 1-2-5 series, cut at the budget.
LADDER_STEPS = (1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000, 200_000, 500_000,
                1_000_000)
#: Episodes at every checkpoint: as many as a final evaluation, so a plateau is not noise.
LADDER_EPISODES = 20
#: The long budget per algorithm, from the ladder on Hopper, HalfCheetah and Pen (see
#: docs/downstream.md): BC's curves are on their plateau by 200k steps but for Hopper's Multi;
#: the others are measured to 50k, where some still climb, so 50k is their lower bound.
LONG_STEPS = {"bc": 200_000, "crr": 50_000, "td3bc": 50_000, "iql": 50_000}


def budget_names() -> tuple[str, ...]:
    """Every budget ``spec_for`` knows."""
    return (*BUDGETS, LONG)


def ladder(steps: int) -> list[int]:
    """The checkpoints of a policy trained for ``steps``: the ladder below it, then ``steps``."""
    if steps < 1:
        raise MbbenchError(f"a ladder needs at least 1 gradient step, got {steps}")
    return [s for s in LADDER_STEPS if s < steps] + [steps]


def ladder_spec(algorithm: str, steps: int, episodes: int = LADDER_EPISODES,
                backend: str = "torch") -> TrainingSpec:
    """The training spec of one ladder policy: every checkpoint on ``episodes`` episodes."""
    return TrainingSpec(algorithm, steps=steps, checkpoint_steps=tuple(ladder(steps)[:-1]),
                        eval_episodes=episodes, curve_episodes=episodes, backend=backend)


def spec_for(algorithm: str, budget: str = "standard", backend: str = "torch",
             steps: int | None = None, eval_every: int | None = None,
             eval_episodes: int | None = None) -> TrainingSpec:
    """The training spec of ``algorithm`` under ``budget``, with explicit overrides (under
    the long budget, ``steps`` replaces the algorithm's and ``eval_episodes`` every
    checkpoint's; its checkpoints are the ladder's, so ``eval_every`` is refused)."""
    if budget == LONG:
        if eval_every:
            raise MbbenchError("the long budget evaluates at the ladder's checkpoints; "
                               "eval_every does not apply to it")
        if steps is None and algorithm not in LONG_STEPS:
            raise MbbenchError(f"the long budget has no steps for {algorithm!r} (it has "
                               f"{', '.join(LONG_STEPS)}); give them explicitly")
        return ladder_spec(algorithm, steps or LONG_STEPS[algorithm],
                           eval_episodes or LADDER_EPISODES, backend)
    if budget not in BUDGETS:
        raise MbbenchError(f"unknown budget {budget!r}; known: {', '.join(budget_names())}")
    overrides = {"steps": steps, "eval_every": eval_every, "eval_episodes": eval_episodes}
    settings = {**BUDGETS[budget], **{k: v for k, v in overrides.items() if v is not None}}
    return TrainingSpec(algorithm, backend=backend, **settings)
