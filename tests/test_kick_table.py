"""The kick-outcome table: calibration, the table env's MDP, and its agreement with physics kicks."""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course import calibration
from rldt_course.envs.kick_table import (
    DEFAULT_TABLE, FIXED_BALL_TABLE, PenaltyKickTableEnv, kick_table_path, load_kick_table,
)
from rldt_course.envs.penalty_kick import (
    KICK, MOVE_IN, MOVE_OUT, SCOREABLE_BALL_OFFSETS_MM, SCOREABLE_RATE, NaoPenaltyKickEnv, foot_shift_bin,
)
from rldt_course.nao.interface import FALL, GOAL, MISS
from test_penalty_kick_env import FakeNao

OFFSETS = [0.0, 10.0, 20.0, 30.0, 40.0]
KICKS = 8


@pytest.fixture(scope="module")
def fake_table(tmp_path_factory):
    """A table calibrated on the scripted robot (kick noise 3 mm, stands at 142..170 mm, falls arriving at 174 mm)."""
    out = tmp_path_factory.mktemp("table") / "fake_table.npz"
    factory = functools.partial(FakeNao, kick_noise_mm=3.0)
    calibration.calibrate(OFFSETS, kicks=KICKS, seed=0, out=out, n_jobs=1, robot_factory=factory, progress=False)
    return out


def run(env, actions, seed=None, options=None):
    observation, info = env.reset(seed=seed, options=options)
    steps = []
    for action in actions:
        steps.append(env.step(action))
        if steps[-1][2] or steps[-1][3]:
            break
    return observation, info, steps


def test_calibration_counts(fake_table):
    table = load_kick_table(fake_table)
    assert table.offsets_mm.tolist() == OFFSETS
    start = table.start_index
    assert table.foot_shifts_mm[start] == 146.0 and table.leg_bins[start] == foot_shift_bin(146.0)
    np.testing.assert_array_equal(table.leg_bins, np.arange(len(table.foot_shifts_mm)))  # position = feature bin
    np.testing.assert_array_equal(table.goals + table.misses + table.kick_falls, table.kicks)
    # Every position the scripted robot stands at (142..170 mm) got KICKS kicks at every offset ...
    standing = (table.foot_shifts_mm >= 142) & (table.foot_shifts_mm <= 170)
    assert np.all(table.kicks[:, standing] == KICKS)
    # ... and where it falls (174 mm) every arrival was a fall, so nothing farther was tried.
    j = int(np.nonzero(table.foot_shifts_mm == 174.0)[0][0])
    assert table.arrivals[:, j].sum() > 0 and np.all(table.move_falls[:, j] == table.arrivals[:, j])
    assert np.all(table.kicks[:, j] == 0)
    assert table.arrivals[:, table.foot_shifts_mm > 174].sum() == 0
    # The scripted robot scores best 132 + offset mm from the hip (where it can stand there).
    rates = table.goal_rate()
    for i, offset in enumerate(OFFSETS):
        if 142 <= 132 + offset <= 170:
            best = table.foot_shifts_mm[np.nanargmax(rates[i])]
            assert abs(best - (132 + offset)) <= 4
    # The ball bins seen in each cell sum to the upright visits there.
    assert table.ball_bins[:, standing].sum() > 0
    assert table.metadata["seed"] == 0 and table.metadata["kicks_per_cell"] == KICKS
    assert table.scoreable_ranges() == [(10.0, 40.0)]  # at 0 mm it would have to stand at 132 mm


def test_calibration_is_per_episode_seeded_and_resumes(tmp_path, fake_table):
    factory = functools.partial(FakeNao, kick_noise_mm=3.0)
    out = tmp_path / "one.npz"
    # An interrupted run: offset 30 mm finished (its counts are in <out>.partial/), 20 mm did not.
    calibration._run_offset(30.0, KICKS, 0, tmp_path / "one.partial", factory, 160, 120)
    resumed = calibration.calibrate([20.0, 30.0], kicks=KICKS, seed=0, out=out, n_jobs=1,
                                    robot_factory=functools.partial(CountingNao, kick_noise_mm=3.0),
                                    progress=False)
    assert CountingNao.offsets_kicked == {20.0}  # 30 mm was not kicked again
    full = load_kick_table(fake_table)
    for offset in (20.0, 30.0):  # the same counts as in the full sweep: seeds are per episode
        i, k = full.offset_index(offset), resumed.offset_index(offset)
        np.testing.assert_array_equal(resumed.goals[k], full.goals[i])
        np.testing.assert_array_equal(resumed.ball_bins[k], full.ball_bins[i])
    assert not (tmp_path / "one.partial").exists()  # cleaned up once the table is written


class CountingNao(FakeNao):
    """The scripted robot, remembering which ball offsets it was asked to kick."""

    offsets_kicked: set = set()

    def reset(self, ball_offset_mm, rng):
        CountingNao.offsets_kicked.add(float(ball_offset_mm))
        super().reset(ball_offset_mm, rng)


def test_table_env_spaces_match_the_physics_env(fake_table):
    env = PenaltyKickTableEnv(table=fake_table)
    physics = NaoPenaltyKickEnv(robot=FakeNao())
    assert env.observation_space == physics.observation_space
    assert env.action_space == physics.action_space
    assert env.max_reward == physics.max_reward == 20.0


def test_table_env_check_env(fake_table):
    check_env(PenaltyKickTableEnv(table=fake_table).unwrapped, skip_render_check=False)
    check_env(PenaltyKickTableEnv(table=fake_table, ball_offset_mm=None).unwrapped)


def test_table_env_rewards_and_info(fake_table):
    env = PenaltyKickTableEnv(table=fake_table)
    observation, info, steps = run(env, [MOVE_OUT, MOVE_OUT, MOVE_OUT, KICK], seed=0)
    assert set(info) == {"outcome", "foot_shift_mm", "ball_offset_mm", "ball_pixel_x"}
    assert info["foot_shift_mm"] == 146.0 and info["ball_offset_mm"] == 30.0
    assert [s[1] for s in steps[:3]] == [-1.0, -1.0, -1.0]
    assert [s[4]["foot_shift_mm"] for s in steps[:3]] == [150.0, 154.0, 158.0]
    assert [s[0][1] for s in steps[:3]] == [observation[1] + 1, observation[1] + 2, observation[1] + 3]
    last = steps[-1]
    assert last[2] and last[4]["outcome"] in (GOAL, MISS)
    assert last[1] == {GOAL: 20.0, MISS: -2.0}[last[4]["outcome"]]
    np.testing.assert_array_equal(last[0], steps[2][0])  # terminal observation: the kick's state
    # Moving out until the robot falls: -1 per move, then -20 at 174 mm, as the scripted robot did.
    _, _, steps = run(env, [MOVE_OUT] * 30, seed=1)
    assert [s[1] for s in steps] == [-1.0] * 6 + [-20.0]
    assert steps[-1][4]["outcome"] == FALL and steps[-1][4]["foot_shift_mm"] == 174.0
    # Moving in past the workspace (the feature's first bin, 142 mm) is a fall.
    _, _, steps = run(env, [MOVE_IN] * 30, seed=1)
    assert [s[1] for s in steps] == [-1.0] * 1 + [-20.0]
    assert steps[-1][4]["outcome"] == FALL and steps[-1][4]["foot_shift_mm"] == 142.0


def test_table_env_kick_frequencies_follow_the_table(fake_table):
    table = load_kick_table(fake_table)
    env = PenaltyKickTableEnv(table=fake_table)
    i, j = table.offset_index(30.0), int(np.nonzero(table.foot_shifts_mm == 158.0)[0][0])
    n = 4000
    goals = sum(run(env, [MOVE_OUT] * 3 + [KICK], seed=s)[2][-1][4]["outcome"] == GOAL for s in range(n))
    expected = table.goals[i, j] / table.kicks[i, j]
    assert abs(goals / n - expected) < 4 * math.sqrt(expected * (1 - expected) / n) + 1e-9


def test_table_env_ball_feature_and_pixels(fake_table):
    table = load_kick_table(fake_table)
    env = PenaltyKickTableEnv(table=fake_table)
    observation, info, steps = run(env, [MOVE_OUT, MOVE_IN, MOVE_IN], seed=4)
    # The scripted camera does not move with the leg: the ball bin is the same all episode.
    assert {s[0][0] for s in steps} == {observation[0]}
    assert info["ball_pixel_x"] == 2 * observation[0] + 0.5
    i = table.offset_index(30.0)
    seen = np.nonzero(table.ball_bins[i, table.start_index])[0]
    bins = {int(env.reset(seed=s)[0][0]) for s in range(300)}
    assert bins <= set(seen.tolist()) and len(bins) == len(seen)  # every observed bin, nothing else


def test_table_env_offsets_between_grid_points_mix_the_neighbours(fake_table):
    table = load_kick_table(fake_table)
    rates = table.goal_rate()
    j = int(np.nonzero(table.foot_shifts_mm == 154.0)[0][0])
    env = PenaltyKickTableEnv(table=fake_table, ball_offset_mm=25.0)
    n = 3000
    goals = sum(run(env, [MOVE_OUT, MOVE_OUT, KICK], seed=s)[2][-1][4]["outcome"] == GOAL for s in range(n))
    expected = (rates[2, j] + rates[3, j]) / 2
    assert abs(rates[2, j] - rates[3, j]) > 0.3  # the two neighbours differ, so mixing them shows
    assert abs(goals / n - expected) < 4 * math.sqrt(max(expected * (1 - expected), 0.01) / n)


def test_table_env_random_offsets_and_seeds(fake_table):
    env = PenaltyKickTableEnv(table=fake_table, ball_offset_mm=None)
    offsets = [env.reset(seed=s)[1]["ball_offset_mm"] for s in range(100)]
    assert all(10.0 <= o <= 40.0 for o in offsets) and len(set(offsets)) > 50
    trace = [repr(run(env, [MOVE_OUT, MOVE_IN, MOVE_OUT, KICK], seed=9)) for _ in range(2)]
    assert trace[0] == trace[1]
    assert repr(run(env, [MOVE_OUT, KICK], seed=9)) != repr(run(env, [MOVE_OUT, KICK], seed=10))


def test_table_env_bad_input(fake_table, tmp_path):
    with pytest.raises(ValueError, match=r"calibrated range 0\.\.40 mm"):
        PenaltyKickTableEnv(table=fake_table, ball_offset_mm=60.0)
    env = PenaltyKickTableEnv(table=fake_table)
    with pytest.raises(ValueError, match=r"calibrated range 0\.\.40 mm"):
        env.reset(options={"ball_offset_mm": -5.0})
    with pytest.raises(ValueError, match="off the field"):
        PenaltyKickTableEnv(table=fake_table, ball_offset_mm=math.nan)
    env.reset(seed=0)
    for action in (3, -1, 0.5, "out"):
        with pytest.raises(ValueError, match=r"Discrete\(3\)"):
            env.step(action)
    env.step(KICK)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(KICK)
    with pytest.raises(FileNotFoundError, match="calibrate"):
        PenaltyKickTableEnv(table=tmp_path / "missing.npz")
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a table")
    with pytest.raises(ValueError, match="not a kick table"):
        PenaltyKickTableEnv(table=broken)


def test_table_env_render(fake_table):
    env = PenaltyKickTableEnv(table=fake_table, render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3


def test_calibrate_command_line_errors(capsys):
    with pytest.raises(SystemExit):
        calibration.main(["--offsets", "0:abc:2"])
    assert "start:stop:step" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        calibration.main(["--kicks", "0"])
    assert calibration._parse_offsets("0:8:2") == [0.0, 2.0, 4.0, 6.0, 8.0]
    assert calibration._parse_offsets("30,80") == [30.0, 80.0]
    with pytest.raises(ValueError, match="increasing"):
        calibration.calibrate([30.0, 10.0], kicks=1)


# --- the shipped table ---------------------------------------------------------------------------------
shipped = pytest.mark.skipif(not DEFAULT_TABLE.is_file(), reason="no calibrated table shipped yet")


@shipped
def test_shipped_table_is_consistent_with_the_physics_env_constants():
    table = load_kick_table()
    assert table.metadata["kicks_per_cell"] >= 8
    ranges = [tuple(r) for r in table.metadata["scoreable_ranges_mm"]]
    assert ranges == table.scoreable_ranges(SCOREABLE_RATE)
    # SCOREABLE_BALL_OFFSETS_MM in penalty_kick.py was copied from this table's measured ranges.
    assert [tuple(map(float, r)) for r in SCOREABLE_BALL_OFFSETS_MM] == ranges
    env = gym.make("rldt_course/PenaltyKickTable-v0")
    check_env(env.unwrapped)


@shipped
@pytest.mark.physics
def test_shipped_table_agrees_with_fresh_physics_kicks():
    """Scoring rate at 30 mm, at the table's best leg position and its most uncertain one, against new PyBullet kicks.

    Tolerance: 3 standard errors of the difference of two binomial frequencies (the table's
    kicks and the fresh ones), plus 0.05 for the table's grid and seeds.
    """
    pytest.importorskip("rldt_course.nao.robot")
    table = load_kick_table()
    i = table.offset_index(30.0)
    rates = np.nan_to_num(table.goal_rate()[i], nan=-1.0)
    best = [int(np.argmax(rates)), int(np.argmin(np.abs(rates - 0.5)))]
    env = NaoPenaltyKickEnv(ball_offset_mm=30.0)
    fresh_kicks = 16
    try:
        for j in best:
            moves = int(j) - table.start_index
            action = MOVE_OUT if moves > 0 else MOVE_IN
            goals = 0
            for k in range(fresh_kicks):
                _, _, steps = run(env, [action] * abs(moves) + [KICK], seed=10**6 + 97 * k + int(j))
                goals += steps[-1][4]["outcome"] == GOAL
            p_table, n_table = rates[j], table.kicks[i, j]
            p_fresh = goals / fresh_kicks
            pooled = (p_table * n_table + goals) / (n_table + fresh_kicks)
            sigma = math.sqrt(max(pooled * (1 - pooled), 0.02) * (1 / n_table + 1 / fresh_kicks))
            assert abs(p_fresh - p_table) <= 3 * sigma + 0.05, (
                f"leg {table.foot_shifts_mm[j]:.0f} mm: table {p_table:.2f} vs fresh {p_fresh:.2f}")
    finally:
        env.close()


@pytest.mark.skipif(not FIXED_BALL_TABLE.is_file(), reason="no fixed-ball table shipped yet")
def test_shipped_fixed_ball_table_places_the_ball_exactly():
    """Experiment 1's table: the ball exactly 30 mm left, 40 kicks per position, the same robot as the big table."""
    fixed, big = load_kick_table("fixed_ball"), load_kick_table()
    assert kick_table_path("fixed_ball") == FIXED_BALL_TABLE and kick_table_path(None) == DEFAULT_TABLE
    assert fixed.offsets_mm.tolist() == [30.0]
    assert fixed.metadata["ball_jitter_mm"] == 0.0 and big.metadata["ball_jitter_mm"] == 3.0
    assert fixed.metadata["robot_source_sha256"] == big.metadata["robot_source_sha256"]
    assert fixed.start_index == big.start_index
    np.testing.assert_array_equal(fixed.leg_bins, big.leg_bins)
    kicked = fixed.kicks[0] > 0
    assert fixed.metadata["kicks_per_cell"] == 40 and np.all(fixed.kicks[0, kicked] == 40)
    # Placed exactly, the camera sees the ball in one bin wherever the leg is; by hand, in several.
    seen = fixed.ball_bins[0].sum(axis=1) > 0
    assert np.all((fixed.ball_bins[0, seen] > 0).sum(axis=1) == 1)
    assert (big.ball_bins[big.offset_index(30.0)] > 0).sum(axis=1).max() >= 3
    env = gym.make("rldt_course/PenaltyKickTable-v0", table="fixed_ball")
    check_env(env.unwrapped)
    observations = {tuple(env.reset(seed=seed)[0]) for seed in range(20)}
    assert len(observations) == 1  # every episode begins with the same state
    with pytest.raises(ValueError, match="calibrated range 30..30"):
        gym.make("rldt_course/PenaltyKickTable-v0", table="fixed_ball", ball_offset_mm=50.0)


@pytest.mark.skipif(not FIXED_BALL_TABLE.is_file(), reason="no fixed-ball table shipped yet")
def test_shipped_fixed_ball_table_has_the_papers_shape():
    """Section VI's first experiment, the physics env kicked 40 times from every leg position.

    The paper: the start did not score, 4 MOVE-OUTs scored 85 % and 3 scored 75 %.  Rates are
    frequencies of 40 kicks (standard error up to 0.08), so the start is allowed two standard
    errors above 15 %.
    """
    fixed = load_kick_table("fixed_ball")
    rates = fixed.goal_rate()[0]
    start = fixed.start_index
    assert np.all(fixed.kicks[0] == 40)  # every position of the workspace was kicked from
    assert rates[start] <= 0.15 + 2 * math.sqrt(0.15 * 0.85 / 40)
    best = int(np.nanargmax(rates))
    assert best - start in (3, 4) and 0.70 <= rates[best] <= 0.95
    assert np.sum(rates >= 0.70) <= 3
    # Falls: only past the workspace's ends (the table env's rule), never on arriving inside it.
    assert fixed.move_falls.sum() == 0 and fixed.kick_falls.sum() == 0


def test_calibrate_passes_the_ball_placement_noise_to_the_robot(tmp_path):
    with pytest.raises(ValueError, match="robot_factory"):
        calibration.calibrate([30.0], kicks=1, out=tmp_path / "t.npz", robot_factory=FakeNao, ball_jitter_mm=0.0,
                              progress=False)
    with pytest.raises(SystemExit):
        calibration.main(["--ball-jitter", "-1"])
    # The file of an interrupted run names the noise, so runs with another noise never resume from it.
    assert calibration._partial_path(tmp_path, 30.0, 4, 0, 0.0) != calibration._partial_path(tmp_path, 30.0, 4, 0)


def test_moves_past_the_ends_of_the_workspace_are_falls():
    """A hand-made table: the robot never falls on its own; one offset; start one bin from the outer end."""
    from rldt_course.envs.kick_table import KickTable
    from rldt_course.envs.penalty_kick import FOOT_SHIFT_RANGE_MM, n_leg_bins

    n_leg, n_bins = n_leg_bins(), 81
    ones = np.ones((1, n_leg), dtype=np.int64)
    ball_bins = np.zeros((1, n_leg, n_bins), dtype=np.int64)
    ball_bins[0, :, 40] = 1
    table = KickTable(offsets_mm=np.array([30.0]), foot_shifts_mm=FOOT_SHIFT_RANGE_MM[0] + 4.0 * np.arange(n_leg),
                      leg_bins=np.arange(n_leg), start_index=n_leg - 2, kicks=ones * 4, goals=ones * 4,
                      misses=ones * 0, kick_falls=ones * 0, arrivals=ones * 5, move_falls=ones * 0,
                      ball_bins=ball_bins)
    env = PenaltyKickTableEnv(table=table)
    _, _, steps = run(env, [MOVE_OUT] * 4, seed=0)
    assert [s[1] for s in steps] == [-1.0, -20.0]  # to the last bin, then past it: a fall
    assert steps[-1][4]["outcome"] == FALL and [int(s[0][1]) for s in steps] == [n_leg - 1] * 2
    assert steps[-1][4]["foot_shift_mm"] == FOOT_SHIFT_RANGE_MM[1]
    _, _, steps = run(env, [MOVE_IN] * (n_leg + 2), seed=0)
    assert [s[1] for s in steps] == [-1.0] * (n_leg - 2) + [-20.0]
    assert int(steps[-1][0][1]) == 0 and steps[-1][4]["foot_shift_mm"] == FOOT_SHIFT_RANGE_MM[0]
