"""What the experiments of section VI are: the paper's numbers, the sizes, the agents and the kick tables.

Everything the other stages need to know about the set-up lives here, so the report, the
notebooks and the tests run the same experiments: the same tables by name, the same agents with
the same constants (R-MAX's M above all, the one constant of the comparison the paper does not give).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rldt_course.experiments import make_agent

GRIDWORLD_ID = "rldt_course/GridWorld-v0"
ENVIRONMENTS = {
    "table": "rldt_course/PenaltyKickTable-v0",
    "pybullet": "rldt_course/NaoPenaltyKick-v0",
    "gridworld": GRIDWORLD_ID,
}

# The paper's numbers, quoted from section VI (never printed as measured ones).
PAPER = {
    "fixed_ball_mm": 30.0,
    "best": {"leg_mm": 112, "shifts": 4, "scoring_pct": 85, "expected_reward": 12.7},
    "second": {"leg_mm": 108, "shifts": 3, "scoring_pct": 75, "expected_reward": 11.5},
    "window": (5, 34),  # RL-DT significantly ahead of both others, p < .0005
    "rmax_same_from": 35,
    "final_best": {"RL-DT": 28, "R-MAX": 30, "Q-LEARNING": 18},
    "trials": 30,
    "episodes_fixed": 100,
    "episodes_random": 1500,
    "scoreable": "0-34 mm and 74-130 mm",
    "hard_band_mm": (74.0, 84.0),
}
ALGORITHMS = ("RL-DT", "R-MAX", "Q-LEARNING")
# A measured share of trials "agrees" with the paper's if it is this close (30 trials: +-4.5 trials).
SHARE_TOLERANCE = 0.15

# The kick tables, by the names the package ships them under (rldt_course.envs.kick_table).
# Experiment 1: the paper's simulator placed the ball exactly ("every episode began with this exact
# setup"), so it samples a table calibrated without placement noise; experiment 2 every ball offset.
EXPERIMENT_1_TABLE = "fixed_ball"
EXPERIMENT_2_TABLE = "default"

# R-MAX's M (known_threshold): the paper does not give it, so it is chosen here, before any result,
# for two reasons that depend only on the task:
# 1. M = 1 treats one stochastic kick as the truth. The paper's best position scores 85 %: one kick
#    from it misses 15 % of the time, and R-MAX with M = 1 then models that position as a miss and
#    exploits elsewhere.  With M kicks all of them miss with probability 0.15 ** M: 2.3 % for M = 2,
#    0.34 % for M = 3, so M = 3 is the smallest M that writes the best position off less than 1 % of
#    the time.
# 2. The paper's R-MAX learned at about episode 35. Every KICK ends an episode, so R-MAX needs at
#    least M episodes for each state it can kick from before its model is known: M = 3 puts that at
#    35 if the paper's robot could stand at about a dozen leg positions (35 / 3); the paper does not
#    say how many there were, and M = 1 would need about 35 of them.
# The sweep below shows what other values of M do; it does not choose this one.
RMAX_KNOWN_THRESHOLD = 3
# The Fig. 2 gridworld is deterministic: one visit to a state-action is the truth there (reason 1 does not apply).
GRIDWORLD_KNOWN_THRESHOLD = 1
M_SWEEP = (1, 2, 3, 5)
# The probability that all M kicks from the paper's best position (85 %) miss, for the report.
PAPER_BEST_MISS = 1.0 - PAPER["best"]["scoring_pct"] / 100.0


def smallest_reliable_m(chance: float = 0.01, miss: float = PAPER_BEST_MISS) -> int:
    """The smallest M for which all M kicks from the paper's best position miss less than ``chance`` of the time."""
    return int(math.floor(math.log(chance) / math.log(miss)) + 1)


def write_off_chance(known_threshold: int, miss: float = PAPER_BEST_MISS) -> float:
    """The chance that all M kicks from a position that misses with probability ``miss`` miss (reason 1 above)."""
    return float(miss ** known_threshold) if known_threshold >= 1 else math.nan


@dataclass(frozen=True)
class Sizes:
    """Trials and episodes of the two experiments."""

    trials: int
    episodes_fixed: int
    episodes_random: int


FULL = Sizes(trials=30, episodes_fixed=100, episodes_random=1500)
QUICK = Sizes(trials=10, episodes_fixed=100, episodes_random=200)
GRIDWORLD_FULL = Sizes(trials=30, episodes_fixed=60, episodes_random=0)
GRIDWORLD_QUICK = Sizes(trials=8, episodes_fixed=40, episodes_random=0)


@dataclass(frozen=True)
class AgentSetup:
    """One learner of the comparison: its class and the constructor arguments the experiments give it.

    It is a factory ``setup(env, seed)`` for :func:`rldt_course.experiments.run_trials`, whose run
    record keeps ``agent_kwargs`` (so results of another M are never resumed as this one's).
    """

    agent_class: type
    kwargs: dict = field(default_factory=dict)
    label: str | None = None

    @property
    def name(self) -> str:
        """The name results are filed under ("R-MAX", or the label, e.g. "R-MAX (M = 2)")."""
        return self.label or self.agent_class.name

    @property
    def agent_kwargs(self) -> dict:
        return dict(self.kwargs)

    def __call__(self, env, seed: int, **kwargs):
        return make_agent(self.agent_class, env, seed, {**self.kwargs, **kwargs})


def agents(known_threshold: int = RMAX_KNOWN_THRESHOLD) -> list[AgentSetup]:
    """The three agents of the comparison, in the paper's order, R-MAX with M = ``known_threshold``."""
    from rldt_course.agents import QLearning, RLDT, RMax

    return [AgentSetup(RLDT), AgentSetup(RMax, {"known_threshold": int(known_threshold)}), AgentSetup(QLearning)]


def m_sweep_label(known_threshold: int) -> str:
    """The name the M sweep files R-MAX's results under."""
    return f"R-MAX (M = {int(known_threshold)})"


def m_sweep_agents(values=M_SWEEP) -> list[AgentSetup]:
    """R-MAX once per M of the sweep, each filed under its own name."""
    from rldt_course.agents import RMax

    return [AgentSetup(RMax, {"known_threshold": int(m)}, m_sweep_label(m)) for m in values]
