"""How close each lean offline-RL learner's gradient step comes to what this CPU can do.

For every algorithm, in one run on one thread:

1. FLOP per gradient step, counted by ``torch.utils.flop_counter.FlopCounterMode`` on one step;
2. seconds per step of today's loop (``learner.update`` on seeded minibatches);
3. the attainable rate: the same matrix products (every ``mm``/``addmm``/``bmm`` the step calls,
   with their shapes, recorded by a dispatch mode), replayed alone back to back;
4. the ratio achieved / attainable, and the ratio of each lever's steps/s to today's loop
   measured in the same run: ``validate_args`` off for ``torch.distributions`` (the Gaussian
   actors build a Normal every step), ``fused`` Adam, and ``torch.compile`` of the update.

Run: python perf/bench_step_throughput.py [--dataset ID] [--steps 300]
     [--algos bc,crr,td3bc,iql] [--levers validate,fused,compile]
(default dataset: the tiered toy; Hopper's sizes: --dataset mbbench/hopper/standard-mixed-v2)
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Callable, Iterator

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

from mbbench.catalog import load_dataset
from mbbench.offline_rl.algorithms import ALGORITHMS
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.training import seeded

_MATMULS = {torch.ops.aten.mm.default, torch.ops.aten.addmm.default, torch.ops.aten.bmm.default}


class _MatmulShapes(TorchDispatchMode):
    """Records the operand shapes of every matrix product dispatched under it."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func in _MATMULS:
            tensors = [a for a in args if isinstance(a, torch.Tensor)]
            self.calls.append((func, tuple(tuple(t.shape) for t in tensors)))
        return func(*args, **(kwargs or {}))


def learner_of(algorithm: str, data: Transitions):
    record = ALGORITHMS[algorithm]
    config = record.config()
    return record.learner(data.observations.shape[1], data.actions.shape[1], config), config


def seconds_per_step(algorithm: str, data: Transitions, steps: int,
                     wrap: Callable | None = None) -> float:
    seeded(0)
    learner, config = learner_of(algorithm, data)
    update = learner.update if wrap is None else wrap(learner.update)
    generator = torch.Generator().manual_seed(0)
    batches = [data.sample(config.batch_size, generator) for _ in range(steps + 20)]
    for step, batch in enumerate(batches[:20], start=1):  # warm-up (and compilation)
        update(batch, step, generator)
    start = time.perf_counter()
    for step, batch in enumerate(batches[20:], start=21):
        update(batch, step, generator)
    return (time.perf_counter() - start) / steps


def flops_and_matmuls(algorithm: str, data: Transitions) -> tuple[int, list[tuple]]:
    seeded(0)
    learner, config = learner_of(algorithm, data)
    generator = torch.Generator().manual_seed(0)
    batch = data.sample(config.batch_size, generator)
    learner.update(batch, 1, generator)
    counter, shapes = FlopCounterMode(display=False), _MatmulShapes()
    with counter, shapes:
        learner.update(batch, 2, generator)
    return counter.get_total_flops(), shapes.calls


def attainable_seconds(calls: list[tuple], repeats: int) -> float:
    """Seconds for one pass over the step's matrix products, with nothing else between them."""
    operands = [(func, [torch.randn(shape) for shape in shapes]) for func, shapes in calls]
    for func, tensors in operands:
        func(*tensors)
    start = time.perf_counter()
    for _ in range(repeats):
        for func, tensors in operands:
            func(*tensors)
    return (time.perf_counter() - start) / repeats


@contextlib.contextmanager
def lever(name: str) -> Iterator[Callable | None]:
    """Switch one lever on for the duration; yield the update wrapper it needs, if any."""
    if name == "validate":
        before = torch.distributions.Distribution._validate_args
        torch.distributions.Distribution.set_default_validate_args(False)
        try:
            yield None
        finally:
            torch.distributions.Distribution.set_default_validate_args(before)
    elif name == "fused":
        adam = torch.optim.Adam

        def fused(*args, **kwargs):
            return adam(*args, **{**kwargs, "fused": True})

        torch.optim.Adam = fused
        try:
            yield None
        finally:
            torch.optim.Adam = adam
    elif name == "compile":
        yield torch.compile
    else:
        raise SystemExit(f"unknown lever {name!r}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", help="dataset id (default: the tiered toy)")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--algos", default=",".join(ALGORITHMS))
    parser.add_argument("--levers", default="validate,fused,compile")
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = Transitions.of_episodes(load_dataset(args.dataset or "toy-tiered"))
    print(f"{args.dataset or 'toy-tiered'}: obs {data.observations.shape[1]}, "
          f"act {data.actions.shape[1]}; one thread; {args.steps} steps each")
    levers = [name for name in args.levers.split(",") if name]
    header = (f"{'algo':<6} {'MFLOP/step':>10} {'steps/s':>8} {'GFLOP/s':>8} "
              f"{'matmul GFLOP/s':>14} {'of attainable':>13}  "
              + "  ".join(f"{name:>9}" for name in levers))
    print(header)
    for algorithm in args.algos.split(","):
        flops, calls = flops_and_matmuls(algorithm, data)
        base = seconds_per_step(algorithm, data, args.steps)
        matmul = attainable_seconds(calls, args.steps)
        ratios = []
        for name in levers:
            with lever(name) as wrap:
                try:
                    faster = base / seconds_per_step(algorithm, data, args.steps, wrap)
                    ratios.append(f"{faster:9.2f}x")
                except Exception as exc:  # a lever that does not run here is reported, not fatal
                    ratios.append(f"{'failed':>9}")
                    print(f"  {algorithm} {name}: {type(exc).__name__}: {exc}"[:200])
        print(f"{algorithm:<6} {flops / 1e6:10.1f} {1 / base:8.1f} {flops / base / 1e9:8.1f} "
              f"{flops / matmul / 1e9:14.1f} {matmul / base:13.2f}  " + "  ".join(ratios))


if __name__ == "__main__":
    main()
