"""CRR, TD3+BC and IQL on the tiered toy: they use the rewards that BC ignores."""

import dataclasses

import numpy as np
import pytest
import torch

from mbbench.errors import MbbenchError
from mbbench.offline_rl.algorithms import ALGORITHMS
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.online import evaluate_online
from mbbench.tasks import get_task

CRITICS = ("crr", "td3bc", "iql")  # the algorithms that learn from the rewards


@pytest.fixture(scope="module")
def mix(tiered):
    return Transitions.of_episodes(tiered)


def _return_on_the_toy(policy) -> float:
    return evaluate_online(get_task("toy"), policy.act, n_episodes=16).summary()["return_mean"]


@pytest.fixture(scope="module")
def bc_return_on_the_mix(mix) -> float:
    return _return_on_the_toy(ALGORITHMS["bc"].train(mix, steps=1500, seed=0))


@pytest.mark.slow
@pytest.mark.parametrize("name", CRITICS)
def test_offline_rl_on_the_mix_improves_on_bc_on_the_mix(mix, bc_return_on_the_mix, name):
    """BC on the mix averages the tiers (about -50); the critics steer CRR, TD3+BC and IQL
    towards the experts' return (-13 to -26 with 64-unit layers, seed 0). The layers are small
    to keep the test short: the property is the algorithm's, not the network's."""
    algorithm = ALGORITHMS[name]
    learned = _return_on_the_toy(algorithm.train(mix, steps=1500, seed=0,
                                                 config=algorithm.config(hidden=(64, 64))))
    assert learned > bc_return_on_the_mix + 10.0, (learned, bc_return_on_the_mix)


@pytest.mark.parametrize("name", CRITICS)
def test_training_is_deterministic_and_fails_clearly_when_it_diverges(mix, name):
    algorithm = ALGORITHMS[name]
    train, config, label = algorithm.train, algorithm.config, algorithm.label
    losses = []
    a = train(mix, steps=20, seed=1, on_step=lambda s, loss, actor: losses.append(loss))
    b = train(mix, steps=20, seed=1)
    obs = mix.observations[:16].numpy()
    np.testing.assert_array_equal(a.act(obs), b.act(obs))
    assert len(losses) == 20 and all(np.isfinite(losses))
    poisoned = dataclasses.replace(mix, rewards=torch.full_like(mix.rewards, float("nan")))
    with pytest.raises(MbbenchError, match=f"{label.replace('+', '[+]')} diverged: critic loss "
                                           "nan at gradient step 1"):
        train(poisoned, steps=3, seed=0, config=config(batch_size=8))


@pytest.mark.parametrize("name", ALGORITHMS)
def test_an_interrupted_training_continues_from_its_last_checkpoint(mix, name, tmp_path):
    """Killed after its checkpoint at step 20, a trainer restarted with the same state file
    continues at step 21 and ends bit for bit where an uninterrupted run ends."""
    from mbbench.offline_rl.training import Resume

    trainer, config = ALGORITHMS[name].train, ALGORITHMS[name].config
    whole = trainer(mix, 30, 3)

    def killed_at_25(step, loss, actor):
        if step == 25:
            raise KeyboardInterrupt

    state = tmp_path / "state.pt"
    with pytest.raises(KeyboardInterrupt):
        trainer(mix, 30, 3, config(), killed_at_25, Resume(state, at={10, 20}))
    steps = []
    resumed = trainer(mix, 30, 3, config(), lambda s, loss, actor: steps.append(s),
                      Resume(state, at={10, 20}))
    assert steps[0] == 21 and steps[-1] == 30
    obs = mix.observations[:16].numpy()
    np.testing.assert_array_equal(resumed.act(obs), whole.act(obs))


def test_a_resumed_policy_keeps_the_curve_of_its_first_run(tmp_path, monkeypatch):
    from mbbench import catalog
    from mbbench.offline_rl import policy

    data = catalog.load_dataset("toy-tiered")
    spec = policy.TrainingSpec("bc", 30, eval_every=10, eval_episodes=2, curve_episodes=2)
    rows = np.arange(data.n_transitions)
    toy = get_task("toy")
    whole = policy.train_and_evaluate(toy, data, rows, spec, 0)
    state = tmp_path / "p.partial.pt"
    evaluate = policy.evaluate_online
    calls = []

    def dies_at_the_third_evaluation(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(policy, "evaluate_online", dies_at_the_third_evaluation)
    with pytest.raises(KeyboardInterrupt):
        policy.train_and_evaluate(toy, data, rows, spec, 0, resume_path=state)
    monkeypatch.setattr(policy, "evaluate_online", evaluate)
    assert state.is_file()
    resumed = policy.train_and_evaluate(toy, data, rows, spec, 0, resume_path=state)
    assert resumed == whole and not state.exists()
