"""The task table: every number that decides a dataset, in one place a reader can diff.

Each task names its environment, its domain, the reference returns used for normalised scores
(and where they come from), and one recipe per preset: the algorithm, training budget, seeds,
exploration noise and collection budget. The generator reads these and has no constants of its
own.

Presets:
  * ``smoke``: seconds to minutes, for integration tests; policies are barely trained.
  * ``standard``: the published board; PPO everywhere so that it is computable on a 2-core CPU.
  * ``fresh``: the fresh-data suite, apart from the board and never tuned on: the standard
    zoo's policies collected under other rollout seeds, another noise and fewer episodes.
  * ``paper``: the paper's algorithms (appendix I, Table 7) and sizes (3M transitions per
    dataset, i.e. 500k per policy), for big machines or a Ray cluster.
  * ``pair``: the paper's own TriFinger layout, one expert and one weak behaviour (TriFinger
    tasks only; ``standard`` is the benchmark's six-behaviour layout there too).

Scripted tasks (TriFinger) have no training: their recipes name the behaviours, each a
controller parameter file (:class:`Behaviour`), and the select stage measures them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from mbbench.errors import MbbenchError

PRESETS = ("smoke", "standard", "paper", "fresh", "pair")
VARIANTS = ("mixed", "imbalanced", "noisy")
#: The task domains, in the order the boards list them (and average them, one row each).
DOMAINS = ("locomotion", "hand", "trifinger", "toy")

D4RL_SOURCE = "D4RL infos.py REF_MIN_SCORE / REF_MAX_SCORE"

# Seeds and targets shared by every task and preset: with the recipes below they decide every
# byte of a dataset, and the generator reads them from here.
#: Episodes of every checkpoint evaluation use env seeds EVAL_SEED, EVAL_SEED + 1, ...
EVAL_SEED = 1_000_000
#: The select stage re-evaluates its contenders on seeds CONFIRM_SEED, ... (disjoint).
CONFIRM_SEED = 2_000_000
#: Behaviour ``label`` collects its episodes with seeds COLLECT_SEED + label * SEED_STRIDE + j.
COLLECT_SEED = 100_000_000
SEED_STRIDE = 10_000_000
#: The fresh-data suite collects from FRESH_COLLECT_SEED instead (disjoint from every other).
FRESH_COLLECT_SEED = 200_000_000
#: The fresh suite's collection noise (the board's is 0.2, Ant's 0.1) and episodes per policy.
FRESH_SIGMA = 0.15
FRESH_EPISODES = 40
#: Downstream policies are evaluated online on seeds DOWNSTREAM_EVAL_SEED, ... (disjoint).
DOWNSTREAM_EVAL_SEED = 3_000_000
#: Root of the variant generators: variant i uses default_rng([MIX_SEED, i]).
MIX_SEED = 20_240_721
#: Target share of the tier scale per tier (the selection takes the nearest checkpoints) and
#: the band each tier must fall in for ``tiers_met``.
TIER_TARGETS = {"expert": 1.0, "intermediate": 0.625, "weak": 0.325}
TIER_BANDS = {"expert": (0.85, float("inf")), "intermediate": (0.55, 0.70), "weak": (0.25, 0.40)}
#: Tiers are "clearly apart" when the lowest return of a tier exceeds the highest of the tier
#: below by at least this share of the tier scale (checked on the selection and on the data).
TIER_GAP = 0.05
#: Trajectory share per tier in the imbalanced variant: the paper's 5:5:3:3:1:1 for six
#: behaviours, so 5:1 (expert:weak) for the two-behaviour layout.
TIER_SHARES = {"expert": 5, "intermediate": 3, "weak": 1}
#: The tier of a scripted recipe's floor behaviour: measured for scale 0, never collected.
FLOOR_TIER = "floor"


@dataclass(frozen=True)
class Behaviour:
    """One scripted behaviour policy of a recipe: its name, the tier it is built to hold
    (checked by the select stage, never assumed) and its controller parameters."""

    name: str
    tier: str  # one of TIER_TARGETS, or FLOOR_TIER for the behaviour that sets scale 0
    params: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.tier not in (*TIER_TARGETS, FLOOR_TIER):
            raise MbbenchError(f"behaviour {self.name!r}: unknown tier {self.tier!r}; known: "
                               f"{', '.join((*TIER_TARGETS, FLOOR_TIER))}")



@dataclass(frozen=True)
class Recipe:
    """How one preset builds one task's dataset."""

    algorithm: str  # stable-baselines3 algorithm: "PPO", "SAC" or "TD3"
    train_steps: int  # environment steps of training per seed
    n_seeds: int  # training seeds (the paper: 6; more leave the selection spare candidates)
    checkpoint_every: int  # environment steps between evaluated checkpoints
    eval_episodes: int  # episodes per checkpoint evaluation of the deterministic policy
    transitions_per_policy: int  # collection budget per behaviour policy (whole episodes)
    exploration_sigma: float  # std of the Gaussian noise added to the deterministic action
    n_envs: int = 4  # vectorised environments for training
    hyperparameters: tuple[tuple[str, Any], ...] = ()  # extra SB3 constructor arguments
    vecnormalize: bool = False  # train behind SB3 VecNormalize (observations and rewards)
    collect_envs: int = 8  # vectorised environments for evaluation and collection
    select_episodes: int = 0  # > 0: re-evaluate the selection's contenders on this many episodes
    collect_seed: int = COLLECT_SEED  # behaviour l's episodes start at collect_seed + l * stride
    episodes_per_policy: int = 0  # > 0: collect this many episodes, not transitions_per_policy
    #: scripted recipes: the behaviours, in label order, and the floor; empty: trained ones
    behaviours: tuple[Behaviour, ...] = ()
    #: seeds between behaviours' first episodes; 0: every behaviour starts from the same
    #: seeds (common random numbers: the tiers compare on the same start states)
    seed_stride: int = SEED_STRIDE
    #: "module:function" of ``(env, first observation) -> float``: the behaviours' episode
    #: seeds are dealt from one pool in blocks of alike starts by it
    #: (:mod:`mbbench.generate.start_plan`), instead of the stride; needs
    #: ``episodes_per_policy``
    matched_starts: str | None = None

    def __post_init__(self) -> None:
        if self.matched_starts and self.episodes_per_policy < 1:
            raise MbbenchError("a recipe with matched_starts sets episodes_per_policy: the "
                               "plan deals a known number of episodes to every behaviour")

    @property
    def scripted(self) -> bool:
        return bool(self.behaviours)

    @property
    def collected(self) -> tuple[Behaviour, ...]:
        """The scripted behaviours that go into the datasets (all but the floor)."""
        return tuple(b for b in self.behaviours if b.tier != FLOOR_TIER)

    def algorithm_kwargs(self) -> dict[str, Any]:
        return dict(self.hyperparameters)

    @property
    def learning_starts(self) -> int:
        """Steps of random warm-up before an off-policy learner's first gradient step: a
        checkpoint taken up to then is still the untrained network (``learning_starts`` as
        given to SB3; 0 where not given, as every checkpoint is at least 1,024 steps in)."""
        return int(self.algorithm_kwargs().get("learning_starts", 0))


@dataclass(frozen=True)
class Task:
    """One benchmark task: its environment, reference returns and per-preset recipes."""

    name: str  # short name used in dataset ids: mbbench/<name>/<preset>-<variant>-v0
    env_id: str  # Gymnasium id
    domain: str  # one of DOMAINS
    ref_random: float | None  # return of a uniformly random policy (normalised score 0)
    ref_expert: float | None  # return of an expert policy (normalised score 1)
    ref_source: str  # where the two reference numbers come from
    recipes: dict[str, Recipe] = field(default_factory=dict)
    notes: str = ""
    tier_floor: str = "random"  # scale 0 of the tiers: "random" reference or "untrained" return
    #: "module:function" that makes ``env_id`` known to ``gym.make`` (idempotent), for envs
    #: outside Gymnasium's own registry; None for those inside it
    register: str | None = None

    def __post_init__(self) -> None:
        if "standard" in self.recipes and "fresh" not in self.recipes:
            self.recipes["fresh"] = fresh_recipe(self.recipes["standard"])
        if self.domain not in DOMAINS:
            raise MbbenchError(f"task {self.name!r}: unknown domain {self.domain!r}; known: "
                               f"{', '.join(DOMAINS)} (add a new one to tasks.DOMAINS)")

    def recipe(self, preset: str) -> Recipe:
        if preset not in self.recipes:
            raise MbbenchError(
                f"task {self.name!r} has no preset {preset!r}; known: {', '.join(self.recipes)}"
            )
        return self.recipes[preset]

    def normalised_score(self, returns):
        """(return - random) / (expert - random), as D4RL; None where no reference exists."""
        if self.ref_random is None or self.ref_expert is None:
            return None
        return (returns - self.ref_random) / (self.ref_expert - self.ref_random)


def fresh_recipe(standard: Recipe, sigma: float = FRESH_SIGMA,
                 episodes: int = FRESH_EPISODES) -> Recipe:
    """The fresh-data suite's recipe of a task: its standard policies (the zoo's), collected
    from other seeds under another noise (:data:`FRESH_SIGMA`) and for fewer episodes each
    (:data:`FRESH_EPISODES`), unless the task names its own (TriFinger's torques)."""
    return dataclasses.replace(standard, collect_seed=FRESH_COLLECT_SEED,
                               exploration_sigma=sigma, episodes_per_policy=episodes)


#: SB3 PPO settings measured on the project's 2-core machines: 4 envs, 512 steps each per
#: update, minibatches of 64, defaults otherwise.
STANDARD_PPO = (("n_steps", 512), ("batch_size", 64))
#: Smoke: 4 updates of 1,024 steps, each followed by a checkpoint, so selection has 5 per seed.
SMOKE_PPO = (("n_steps", 256), ("batch_size", 64), ("n_epochs", 4))


#: PPO's initial action std of 1 made Ant flip and fall; log std -1 behind VecNormalize walks
#: (also Walker2d's, Humanoid's, Pen's and Door's recipe). Why: docs/generation.md.
CAUTIOUS_PPO = (("policy_kwargs", {"log_std_init": -1.0}),)
#: Ant's collection noise: under N(0, 0.2) its tiers did not hold in the data.
ANT_SIGMA = 0.1


def default_recipes(paper_algorithm: str, paper_sigma: float, standard_steps: int,
             vecnormalize: bool = False, eval_episodes: int = 5,
             ppo_extra: tuple[tuple[str, Any], ...] = (),
             standard_seeds: int = 6, select_episodes: int = 50,
             standard_sigma: float = 0.2) -> dict[str, Recipe]:
    """The three presets of a task: smoke (tests), standard (the board), paper (Table 7).

    The standard and paper presets measure the selection's contenders as behaviour policies
    (actor plus the collection noise) on ``select_episodes`` fresh episodes, so the tiers hold
    in the data: under N(0, 0.2) the deterministic ranking inverted on Hopper, Walker2d, Ant
    and Hammer (collected means per tier in the zoo README)."""
    return {
        "smoke": Recipe("PPO", 4_096, 6, 1_024, 2, 2_000, 0.2, hyperparameters=SMOKE_PPO,
                        collect_envs=4),
        "standard": Recipe("PPO", standard_steps, standard_seeds, standard_steps // 20,
                           eval_episodes, 100_000, standard_sigma,
                           hyperparameters=STANDARD_PPO + ppo_extra, vecnormalize=vecnormalize,
                           select_episodes=select_episodes),
        "paper": Recipe(paper_algorithm, 1_000_000, 6, 50_000, 10, 500_000, paper_sigma,
                        n_envs=1, select_episodes=select_episodes),
    }


#: Pen: VecNormalize, log std -1, 100 evaluation episodes (25 hid any trend); docs/generation.md.
PEN_RECIPES = default_recipes("SAC", 0.2, 400_000, vecnormalize=True, eval_episodes=100,
                       ppo_extra=CAUTIOUS_PPO, select_episodes=200)

#: Door, on the corrected (v2) reward: one seed's 1M-step curve spans weak to expert, so the
#: tiers come from the random floor; 10 evaluation episodes (its return hardly varies).
DOOR_RECIPES = default_recipes("TD3", 0.2, 1_000_000, vecnormalize=True, eval_episodes=10,
                        ppo_extra=CAUTIOUS_PPO)

#: Hammer: an episode drives the nail or not, so contenders are measured again on 300
#: episodes (``select_episodes``); 1M steps, as Door. Why: docs/generation.md.
HAMMER_RECIPES = default_recipes("SAC", 0.2, 1_000_000, vecnormalize=True, eval_episodes=20,
                          select_episodes=300)


#: Ant's standard preset trains SAC (rl-baselines3-zoo's recipe, 200k steps, a checkpoint
#: every 10k, collected under N(0, 0.1)): PPO's tiers did not hold in the data. The 10k
#: checkpoint, before the first gradient step, is the untrained network and is skipped.
ANT_SAC = (("learning_starts", 10_000), ("buffer_size", 200_000))
ANT_RECIPES = {
    **default_recipes("SAC", 0.2, 200_000),  # smoke and paper as every task's; standard replaced
    "standard": Recipe("SAC", 200_000, 6, 10_000, 10, 100_000, ANT_SIGMA, n_envs=1,
                       hyperparameters=ANT_SAC, select_episodes=50),
}


#: TriFinger: the torque noise of collection (Nm, of the +-0.397 limit) and of the fresh suite.
TRIFINGER_SIGMA = 0.02
TRIFINGER_FRESH_SIGMA = 0.03


def scripted_recipes(six: tuple[Behaviour, ...], pair: tuple[Behaviour, ...],
                     six_episodes: int, pair_transitions: int,
                     select_episodes: int) -> dict[str, Recipe]:
    """A scripted task's presets: ``standard`` (six behaviours), ``pair`` (the paper's expert
    and weak) and ``fresh`` (the pair's behaviours from other seeds under other noise,
    :data:`FRESH_EPISODES` per behaviour as every task's fresh data, so that the imbalanced
    variant's minority keeps 8 episodes, above every method's cluster minimum; Lift's
    ``fresh-v0`` had 20, and 4). Every behaviour is collected from episode seeds of its own:
    on shared seeds (Push ``pair-v0``, ``standard-v0``) every method grouped the episodes by
    their seed, whose cube pose and goal are most of a state's variance. The six are close
    in return, so their seeds are dealt in blocks of alike starts (``matched_starts``, the
    cube's distance from the goal: :mod:`mbbench.generate.start_plan`), ``six_episodes``
    each, so that their tiers compare on the same spread of starts; the pair's tiers are far
    enough apart to hold on seeds drawn apart (docs/generation.md)."""
    def recipe(behaviours: tuple[Behaviour, ...], transitions: int, **layout: Any) -> Recipe:
        # one env per process: the simulator, not the (per-row) controller, sets the pace
        return Recipe("scripted", 0, 0, 0, 0, transitions, TRIFINGER_SIGMA, n_envs=1,
                      collect_envs=1, select_episodes=select_episodes, behaviours=behaviours,
                      **layout)

    paper_pair = recipe(pair, pair_transitions)
    six_layout = recipe(six, 0, episodes_per_policy=six_episodes,
                        matched_starts="mbbench.generate.trifinger_env:cube_goal_distance")
    return {"standard": six_layout, "pair": paper_pair,
            "fresh": fresh_recipe(paper_pair, TRIFINGER_FRESH_SIGMA)}


#: Push behaviours: fingertip impedance controllers (mbbench.generate.trifinger_controller)
#: that differ in grasp, gains, forces and the pose of a finger that takes no part; the select
#: stage measures their tiers, and zoo/README.md lists them with their returns and success
#: rates (why these: the screening there and in docs/generation.md). The pair layout is the
#: paper's, one expert and one weaker behaviour: two pinches whose resting fingers differ
#: (finger 2 held out, finger 1 folded up), so that k-means on TAAT splits them
#: (perf/trifinger_screen.py --pairs; a same-grasp pair was never split). The six: two
#: three-finger surround grasps apart in gains (experts), the 0-1 pinch with finger 2 held out
#: or folded up (intermediates), the 0-2 pinch folded up and a slow surround (weak).
PUSH_IDLE = Behaviour("idle", FLOOR_TIER, (("carry", 0.0),))
PUSH_PINCH = (("grip", 0.5), ("kd", 1.0))
HELD_OUT = (("rest_reach", 0.05), ("rest_lift", 0.04))  # the resting finger 5 cm out, 4 up
FOLDED_UP = (("rest_reach", -0.034), ("rest_lift", 0.114))  # and folded up toward its base
PINCH_01 = (("fingers", "01"), *PUSH_PINCH, ("carry", 1.5))
PINCH_02 = (("fingers", "02"), *PUSH_PINCH, ("carry", 0.8))
PUSH_RECIPES = scripted_recipes(
    six=(PUSH_IDLE, Behaviour("surround-fast", "expert"),
         Behaviour("surround-stiff", "expert", (("kp", 220.0), ("max_force", 1.0))),
         Behaviour("pinch-01-out", "intermediate", (*PINCH_01, *HELD_OUT)),
         Behaviour("pinch-01-up", "intermediate", (*PINCH_01, *FOLDED_UP)),
         Behaviour("pinch-02-up", "weak", (*PINCH_02, *FOLDED_UP)),
         Behaviour("surround-lazy", "weak", (("carry", 0.4),))),
    pair=(PUSH_IDLE, Behaviour("pinch-01-out", "expert", (*PINCH_01, *HELD_OUT)),
          Behaviour("pinch-02-up", "weak", (*PINCH_02, *FOLDED_UP))),
    six_episodes=34, pair_transitions=45_000, select_episodes=24)

def _floor_carry(behaviour: Behaviour) -> Behaviour:
    """A Push behaviour on Lift, carrying the cube to the goal's xy on the floor (``lift`` 0):
    no controller here lifts the cube and holds it (docs/generation.md, "Lift")."""
    return Behaviour(behaviour.name, behaviour.tier, (*behaviour.params, ("lift", 0.0)))


#: Lift's weak behaviours carry slower than Push's, since a slow carry still arrives within
#: Lift's 1,500 steps: the 0-2 pinch at 0.4 N, not 0.8 (on Lift's screen the 0.8 N pinch
#: returned 249, beside the intermediates' 256 and 257 on the same 8 episodes; at 0.4 N 193),
#: and the surround at 0.25 N, not 0.4 (collected at 0.4 N it returned 244.1 against the
#: intermediates' 246.2 and 271.6, ordered but not apart; on the screen 212, at 0.25 N 184).
LIFT_WEAK = {
    "pinch-02-up": Behaviour("pinch-02-up-slow", "weak",
                             (("fingers", "02"), *PUSH_PINCH, ("carry", 0.4), *FOLDED_UP)),
    "surround-lazy": Behaviour("surround-crawl", "weak", (("carry", 0.25),)),
}


def _lift_six(push_six: tuple[Behaviour, ...]) -> tuple[Behaviour, ...]:
    """Push's six on Lift, its weak behaviours replaced by :data:`LIFT_WEAK`'s."""
    return tuple(LIFT_WEAK.get(b.name, b) for b in push_six)


#: Lift behaviours: Push's, each carrying the cube under the goal instead of up to it. Their
#: returns come from how near the goal pose the cube ends, so the tiers measure how far under
#: the goal each one brings it; none succeeds. Screened with perf/trifinger_screen.py --task
#: trifinger-lift before they are collected.
LIFT_RECIPES = scripted_recipes(
    six=tuple(_floor_carry(b) for b in _lift_six(PUSH_RECIPES["standard"].behaviours)),
    pair=tuple(_floor_carry(b) for b in PUSH_RECIPES["pair"].behaviours),
    six_episodes=30, pair_transitions=45_000, select_episodes=12)


def _trifinger_note(task: str, caveat: str = "") -> str:
    """The board's note for a TriFinger task; ``caveat`` says what its behaviours cannot do."""
    return (f"TriFinger {task} in simulation (trifinger-rl-datasets' SimTriFingerCubeEnv, the "
            "mbbench[trifinger] extra) with scripted behaviour policies; no reference returns, "
            "so normalised scores are not reported and the tier scale runs from the idle "
            f"controller{caveat}")


_ADROIT_NOTE = (
    "Door and Hammer run on mbbench/AdroitHand*-v2: gymnasium-robotics 1.4.2's v1 with upstream "
    "v2's corrected hand-to-object reward term (mbbench.generate.adroit_v2); Pen is unaffected."
)

_ADROIT_REGISTER = "mbbench.generate.adroit_v2:register_adroit_envs"
_TRIFINGER_REGISTER = "mbbench.generate.trifinger_env:register_trifinger_envs"

TASKS: dict[str, Task] = {
    task.name: task
    for task in [
        Task("halfcheetah", "HalfCheetah-v5", "locomotion", -280.178953, 12135.0, D4RL_SOURCE,
             default_recipes("SAC", 0.15, 300_000)),
        Task("hopper", "Hopper-v5", "locomotion", -20.272305, 3234.3, D4RL_SOURCE,
             default_recipes("TD3", 0.2, 300_000)),
        Task("walker2d", "Walker2d-v5", "locomotion", 1.629008, 4592.3, D4RL_SOURCE,
             default_recipes("SAC", 0.15, 300_000, vecnormalize=True, standard_seeds=8)),
        Task("ant", "Ant-v5", "locomotion", -325.6, 3879.7, D4RL_SOURCE, ANT_RECIPES),
        Task("humanoid", "Humanoid-v5", "locomotion", None, None,
             "D4RL has no humanoid references; normalised scores are not reported",
             default_recipes("SAC", 0.2, 300_000, vecnormalize=True, eval_episodes=10,
                      ppo_extra=CAUTIOUS_PPO)),
        Task("hammer", "mbbench/AdroitHandHammer-v2", "hand", -274.856578, 12794.134825156867,
             D4RL_SOURCE, HAMMER_RECIPES, _ADROIT_NOTE, tier_floor="untrained",
             register=_ADROIT_REGISTER),
        Task("door", "mbbench/AdroitHandDoor-v2", "hand", -56.512833, 2880.5693087298737,
             D4RL_SOURCE, DOOR_RECIPES, _ADROIT_NOTE, register=_ADROIT_REGISTER),
        Task("pen", "AdroitHandPen-v1", "hand", 96.262799, 3076.8331017826877,
             D4RL_SOURCE, PEN_RECIPES, _ADROIT_NOTE, register=_ADROIT_REGISTER),
        Task("trifinger-push", "mbbench/TriFingerPush-v0", "trifinger", None, None,
             "no reference returns (tiers: idle controller = 0, best behaviour = 1)",
             PUSH_RECIPES, _trifinger_note("Push"),
             register=_TRIFINGER_REGISTER),
        Task("trifinger-lift", "mbbench/TriFingerLift-v0", "trifinger", None, None,
             "no reference returns (tiers: idle controller = 0, best behaviour = 1); no "
             "behaviour lifts the cube: each carries it under the goal",
             LIFT_RECIPES,
             _trifinger_note("Lift", "; no behaviour lifts the cube, so none succeeds"),
             register=_TRIFINGER_REGISTER),
        Task("toy", "mbbench/PointMass-v0", "toy", None, None,
             "synthetic task (mbbench.generate.toy); no reference returns",
             register="mbbench.generate.point_mass:register_point_mass"),
    ]
}


def get_task(name: str) -> Task:
    """Look a task up by its short name, with a clear error listing the known ones."""
    key = name.lower()
    if key not in TASKS:
        raise MbbenchError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}")
    return TASKS[key]


def check_preset(preset: str) -> str:
    if preset not in PRESETS:
        raise MbbenchError(f"unknown preset {preset!r}; known presets: {', '.join(PRESETS)}")
    return preset


def dataset_name(task: str, preset: str, variant: str) -> str:
    """The Minari id of a benchmark dataset without its ``-vN`` version."""
    if variant not in VARIANTS:
        raise MbbenchError(f"unknown variant {variant!r}; known variants: {', '.join(VARIANTS)}")
    return f"mbbench/{get_task(task).name}/{preset}-{variant}"


def dataset_id(task: str, preset: str, variant: str, version: int = 0) -> str:
    """The Minari id of a benchmark dataset; the version goes up whenever its bytes change
    (see :func:`mbbench.generate.manifest.version_for`)."""
    return f"{dataset_name(task, preset, variant)}-v{version}"
