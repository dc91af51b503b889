"""Exercise 10 (where RL-DT breaks on the slippery lake, and what repairs it), graded against the reference package.

(a) The known-model exploration rule is checked against ``rldt_course.agents.rldt.model_known``
(``RLDT(known_threshold=M)``), on visit tables and on a seeded trial of the slippery lake, mode for
mode.  (b) The joint effect model is checked against ``rldt_course.joint_effects`` on small cases
and on a seeded walk on the lake.  Then the gain: the student's ``JointEffectRLDT`` and RL-DT learn
on the same seeded trials of the slippery lake, and the student's final greedy policy must reach
the goal clearly more often, on the true lake, than RL-DT's.
"""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded
from hypothesis import example, given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.agents import RLDT
from rldt_course.agents.rldt import model_known
from rldt_course.experiments import make_agent, run_episode, trial_seeds
from rldt_course.grading import Exercise
from rldt_course.joint_effects import JointTreeModel, apply_effects, joint_effect
from rldt_course.spaces import StateSpace

EXERCISE = Exercise(
    "ex10_slippery_exploration",
    may_import={"rldt_course.agents": ["RLDT"], "rldt_course.models": ["ModelArrays"], "rldt_course.trees": ["C45Tree"]},
    graded_reference=["rldt_course.agents.rldt:model_known", "rldt_course.joint_effects:joint_effect",
                      "rldt_course.joint_effects:apply_effects", "rldt_course.joint_effects:JointTreeModel"],
)
LAKE = "rldt_course/FactoredFrozenLake-v0"  # slippery by default
MIN_VISITS = 5  # the exercise's default
# The rule, mode for mode: trial 0 with min_visits=1, where the model is known (and exploited) after 10
# episodes while RL-DT's own rule still explores.
N_MODE_EPISODES, MODE_MIN_VISITS = 12, 1
# The gain: trials 0-3 of seed 0, 150 episodes each.  The reference solution's final policies reach the
# goal 0.65 of the time on average, RL-DT's 0.16; the joint model with the paper's rule alone 0.34, the
# known-model rule on RL-DT's own model exactly RL-DT's 0.16 (notebook 10 measures them at full size).
N_TRIALS, N_EPISODES = 4, 150
REQUIRED_GAIN = 0.25  # in the chance that the final greedy policy reaches the goal
# RL-DT replans after almost every step on the slippery lake, and the student's model predicts every
# state-action in plain Python: the trials in the child take tens of seconds on a busy machine.
LAKE_SECONDS = 240.0

visit_tables = arrays(np.int64, st.tuples(st.integers(1, 8), st.integers(1, 4)), elements=st.integers(0, 6))


def reference_acted_in(visits):
    return visits.sum(axis=1) > 0


# --- (a) the exploration rule ------------------------------------------------------------------


@pytest.mark.points(1)
@graded(60)
@given(visits=visit_tables)
def test_acted_in_finds_the_states_with_a_visit(ex, visits):
    got = np.asarray(ex.acted_in(visits.copy()), dtype=bool)
    np.testing.assert_array_equal(got, reference_acted_in(visits))


@pytest.mark.points(1)
@graded(80)
@given(visits=visit_tables, min_visits=st.integers(0, 6))
def test_model_known_matches_the_reference(ex, visits, min_visits):
    assert bool(ex.model_known(visits.copy(), min_visits)) == model_known(visits, min_visits)


@pytest.mark.points(1)
def test_model_known_ignores_states_never_acted_in_and_knows_nothing_at_first(ex):
    assert ex.model_known(np.array([[9, 9], [0, 0], [0, 0]]), 5), "the states never acted in may be holes: skip them"
    assert not ex.model_known(np.array([[9, 4], [0, 0]]), 5)
    assert not ex.model_known(np.zeros((3, 2), dtype=np.int64), 5), "before any visit nothing is known"


def lake_modes(agent_class, **kwargs):
    env = gym.make(LAKE)
    env_seed, agent_seed = trial_seeds(0, 0)
    agent = make_agent(agent_class, env, agent_seed, kwargs)
    rewards = [run_episode(env, agent, seed=env_seed if episode == 0 else None).reward
               for episode in range(N_MODE_EPISODES)]
    return rewards, list(agent.mode_history_), getattr(agent, "known_threshold", None)


def student_lake_modes_in_child(student):
    return lake_modes(student.KnownModelRLDT, min_visits=MODE_MIN_VISITS)


@pytest.mark.slow
@pytest.mark.points(1)
def test_the_known_model_rule_explores_like_the_reference_on_the_slippery_lake(ex):
    ex.start_test(LAKE_SECONDS)
    rewards, modes, known_threshold = ex.run(student_lake_modes_in_child)  # first: an unwritten rule fails at once
    expected_rewards, expected_modes, _ = lake_modes(RLDT, known_threshold=MODE_MIN_VISITS)
    _, paper_modes, _ = lake_modes(RLDT)
    assert expected_modes != paper_modes  # the trial tells the rule from the paper's alone
    assert known_threshold is None, "write the rule in check_policy: leave RLDT's own known_threshold unset"
    step = next((i for i, (e, m) in enumerate(zip(expected_modes, modes)) if e != m), None)
    assert step is None and len(modes) == len(expected_modes), (
        f"on the slippery lake your agent's mode differs from the reference's first at step {step}: explore for "
        "the paper's reason (super().check_policy(state)) and only while model_known(self.visits_, self.min_visits) "
        "is False")
    assert list(rewards) == expected_rewards


# --- (b) the model -----------------------------------------------------------------------------

features = st.lists(st.integers(0, 4), min_size=1, max_size=3)


@pytest.mark.points(1)
@graded(60)
@given(state=features, next_state=features, terminated=st.booleans())
def test_joint_effect_matches_the_reference(ex, state, next_state, terminated):
    n = min(len(state), len(next_state))
    state, next_state = state[:n], next_state[:n]
    got = ex.joint_effect(tuple(state), tuple(next_state), terminated)
    expected = joint_effect(state, next_state, terminated)
    assert tuple(got) == expected, (
        f"joint_effect({tuple(state)}, {tuple(next_state)}, {terminated}) should be {expected}, got {got!r}")


@st.composite
def leaves(draw):
    """(state, a leaf's distribution of joint effects, nvec): effects that may clip at the edges and end episodes."""
    nvec = draw(st.lists(st.integers(1, 4), min_size=1, max_size=3))
    state = tuple(draw(st.integers(0, n - 1)) for n in nvec)
    effects = draw(st.lists(st.tuples(*(st.integers(-2, 2) for _ in nvec), st.booleans()),
                            min_size=1, max_size=6, unique=True))
    weights = np.array(draw(st.lists(st.integers(1, 5), min_size=len(effects), max_size=len(effects))), float)
    return state, dict(zip(effects, weights / weights.sum())), tuple(nvec)


@pytest.mark.points(1)
@graded(80)
@given(leaf=leaves())
# Slippery ice from <1, 1>, moving down: down, left or right, a third each (right into a hole); never diagonal.
@example(leaf=((1, 1), {(1, 0, False): 1 / 3, (0, -1, False): 1 / 3, (0, 1, True): 1 / 3}, (4, 4)))
def test_apply_effects_matches_the_reference(ex, leaf):
    state, effects, nvec = leaf
    continuing, ends = ex.apply_effects(state, dict(effects), nvec)
    expected_continuing, expected_ends = apply_effects(state, effects, nvec)
    got = {tuple(int(v) for v in s): p for s, p in dict(continuing).items() if p > 0}
    assert set(got) == set(expected_continuing), (
        f"apply_effects({state}, {effects}, {nvec}): next states {sorted(got)}, expected {sorted(expected_continuing)} "
        "(keep each feature inside [0, nvec[i] - 1]; effects that end the episode lead to no next state)")
    for next_state, probability in expected_continuing.items():
        assert got[next_state] == pytest.approx(probability)
    assert float(ends) == pytest.approx(expected_ends)


def lake_walk(n_steps: int = 400, seed: int = 3):
    """A seeded random walk on the slippery lake: (state, action, reward, next_state, terminated) experiences."""
    env = gym.make(LAKE)
    rng = np.random.default_rng(seed)
    observation, _ = env.reset(seed=seed)
    experiences = []
    for _ in range(n_steps):
        action = int(rng.integers(4))
        next_observation, reward, terminated, truncated, _ = env.step(action)
        experiences.append((tuple(int(v) for v in observation), action, float(reward),
                            tuple(int(v) for v in next_observation), bool(terminated)))
        observation = env.reset()[0] if terminated or truncated else next_observation
    return experiences


def student_model_in_child(student, experiences):
    model = student.JointEffectModel(StateSpace((4, 4)), 4)
    for experience in experiences:
        model.add(*experience)
    arrays = model.to_arrays()
    return arrays.transitions.toarray(), np.asarray(arrays.rewards), np.asarray(arrays.terminals)


@pytest.mark.points(1)
def test_the_joint_effect_model_is_the_reference_model_on_the_lake(ex):
    experiences = lake_walk()
    reference = JointTreeModel(StateSpace((4, 4)), 4)
    for experience in experiences:
        reference.add(*experience)
    expected = reference.to_arrays()
    transitions, rewards, terminals = ex.run(student_model_in_child, experiences)
    np.testing.assert_allclose(terminals, expected.terminals, atol=1e-12,
                               err_msg="P(the episode ends | s, a) differs: the effects that end it go to `ends`")
    np.testing.assert_allclose(transitions, expected.transitions.toarray(), atol=1e-12,
                               err_msg="the continuing transitions differ from the reference's joint effect model")
    np.testing.assert_allclose(rewards, expected.rewards, atol=1e-12)


# --- the gain over RL-DT -------------------------------------------------------------------------


def goal_chance(q: np.ndarray, lake) -> float:
    """The chance that the greedy policy of ``q`` reaches the goal from the start within an episode's 100 steps."""
    transitions, rewards, _ = lake.true_transitions()
    policy = np.asarray(q).argmax(axis=1)
    states = np.arange(len(policy))
    value = np.zeros(len(policy))
    for _ in range(100):
        value = rewards[states, policy] + transitions[states, policy] @ value
    return float(value[0])


def final_goal_chances(agent_class) -> tuple[list[float], list[str]]:
    """Trials 0..N_TRIALS-1 of seed 0 as run_trials runs them; each final greedy policy's chance of the goal."""
    chances, models = [], []
    for trial in range(N_TRIALS):
        env = gym.make(LAKE)
        env_seed, agent_seed = trial_seeds(0, trial)
        agent = make_agent(agent_class, env, agent_seed)
        for episode in range(N_EPISODES):
            run_episode(env, agent, seed=env_seed if episode == 0 else None)
        chances.append(goal_chance(agent.q_, env.unwrapped))
        models.append(type(agent.model_).__name__)
    return chances, models


def student_goal_chances_in_child(student):
    return final_goal_chances(student.JointEffectRLDT)


@pytest.mark.slow
@pytest.mark.points(3)
def test_joint_effect_rldt_recovers_on_the_slippery_lake(ex):
    ex.start_test(LAKE_SECONDS)
    chances, models = ex.run(student_goal_chances_in_child)  # first: an unwritten exercise fails at once
    reference, _ = final_goal_chances(RLDT)
    assert set(models) == {"JointEffectModel"}, "JointEffectRLDT must plan on your JointEffectModel"
    gain = float(np.mean(chances) - np.mean(reference))
    assert gain >= REQUIRED_GAIN, (
        f"after {N_EPISODES} episodes your final greedy policies reach the goal {np.mean(chances):.2f} of the time "
        f"(trials {np.round(chances, 2).tolist()}), RL-DT's {np.mean(reference):.2f}: a gain of {gain:.2f}, "
        f"below the {REQUIRED_GAIN} required. Both parts are needed: the joint effects (b) and the rule (a)")
