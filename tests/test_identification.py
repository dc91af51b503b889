"""System identification of the kick (rldt_course/identification.py): ranges, the scan's model, and the paper's shape."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rldt_course import identification as I
from rldt_course.nao.interface import FOOT_SHIFT_STEP_MM


def test_the_shipped_robot_uses_values_inside_their_physical_ranges():
    unknowns = I.identified()
    unknowns.check()
    assert set(I.RANGES) == {f.name for f in dataclasses.fields(I.RobotUnknowns)}
    for name, ((low, high), why) in I.RANGES.items():
        assert low <= getattr(unknowns, name) <= high and len(why) > 30
    with pytest.raises(ValueError, match="swing_yaw_spread"):
        dataclasses.replace(unknowns, swing_yaw_spread=0.2).check()
    with pytest.raises(ValueError, match="feet_centre_y_m"):
        I.make_robot(dataclasses.replace(unknowns, feet_centre_y_m=0.1))


def _window_scan(low_mm: float, high_mm: float) -> I.ResponseScan:
    """A hand-made scan: a kick scores when the ball lies low..high mm left of the mark (feet centred),
    and the hip's play turns the ball as if it lay 2 mm farther right per mm of play."""
    offsets = np.arange(-20.0, 80.1, 1.0)
    laterals = np.array([-0.004, 0.0, 0.004])
    effective = offsets[:, None] - 2000 * laterals[None, :]
    goals = ((effective >= low_mm) & (effective <= high_mm)).astype(float)[:, None, :]
    return I.ResponseScan(0.02, 0.146, offsets, np.zeros(1), laterals, 0.975, goals, (142.0, 178.0))


def test_predicted_rates_move_the_ball_4_mm_per_move_and_blur_with_the_hips_play():
    scan = _window_scan(10.0, 22.0)
    still = I.RobotUnknowns(0.0, 0.146, 0.0, 0.0, 0.0, 0.0, 0.02)
    # Ball at 30 mm: m MOVE-OUTs act as the ball 4 m mm farther right, so 2..5 score.
    rates = I.predicted_rates(scan, still, range(-1, 9), 30.0)
    assert rates.tolist() == [0, 0, 0, 1, 1, 1, 1, 0, 0, 0]
    # A placement 4 mm to the left acts like one MOVE-OUT.
    left = dataclasses.replace(still, feet_centre_y_m=FOOT_SHIFT_STEP_MM / 1000)
    assert I.predicted_rates(scan, left, range(-1, 8), 30.0).tolist() == rates[1:].tolist()
    # Play of the hip (and a ball placed by hand) spreads the window's edges.
    for blurred in (I.predicted_rates(scan, dataclasses.replace(still, swing_lateral_spread=0.002), range(-1, 9), 30.0),
                    I.predicted_rates(scan, still, range(-1, 9), 30.0, jitter_mm=4.0)):
        assert 0.5 < blurred.max() < 1.0 and blurred[2] > 0.0 and blurred[7] > 0.0


def test_summary_and_loss_follow_the_targets():
    paper = I.summarize(range(-1, 9), [0, 0, 0.1, 0.3, 0.75, 0.85, 0.3, 0, 0, 0], (0.65, 0.75))
    assert (paper.best_moves, paper.best_rate, paper.second_rate, paper.start_rate) == (4, 0.85, 0.75, 0.0)
    assert paper.positions_at_70 == 2 and I.loss(paper) == pytest.approx(0.0)
    flat = I.summarize(range(-1, 9), [0.4, 0.7, 1, 1, 1, 1, 1, 0.9, 0.5, 0], (1.0, 1.0))
    assert I.loss(flat) > 0.2
    assert I._runs([0, 1, 2, 3, 4, 5], [True, True, False, False, True, True]) == [(0, 1), (4, 5)]


def test_proposals_are_one_per_toe_and_placement_and_ranked_by_the_scans_loss():
    scans = {0.02: _window_scan(10.0, 22.0), 0.03: _window_scan(12.0, 20.0)}
    grid = {"feet_centre_y_m": [0.0, 0.004, 0.008], "swing_lateral_spread": [0.0, 0.002],
            "swing_yaw_spread": [0.0]}
    fixed = {"swing_speed_spread": 0.05, "strike_timing_spread": 0.01}
    proposals = I.ranked(scans, grid, fixed, top=100)
    keys = [(u.toe_corner_radius_m, u.feet_centre_y_m) for u, _, _ in proposals]
    assert len(keys) == len(set(keys)) == 6  # two toes x three placements, one point each
    losses = [score for _, _, score in proposals]
    assert losses == sorted(losses)
    assert I.search(scans, grid, fixed)[2] == losses[0] and len(I.ranked(scans, grid, fixed, top=2)) == 2


def test_neighbours_step_along_one_unknown_and_stay_inside_the_ranges():
    shipped = I.identified()
    steps = {"feet_centre_y_m": 0.002, "swing_yaw_spread": 0.009}
    near = I.neighbours(shipped, steps)
    for u in near:
        u.check()
        changed = [n for n in I.RANGES if getattr(u, n) != getattr(shipped, n)]
        assert len(changed) == 1 and abs(getattr(u, changed[0]) - getattr(shipped, changed[0])) == pytest.approx(
            steps[changed[0]])
    at_edge = dataclasses.replace(shipped, swing_yaw_spread=0.035)
    assert [u.swing_yaw_spread for u in I.neighbours(at_edge, {"swing_yaw_spread": 0.009})] == [pytest.approx(0.026)]


def _checked(label: str, rates, shifted=(0.7, 0.7)) -> I.Checked:
    achieved = I.summarize(range(-1, 9), rates, shifted)
    return I.Checked(I.identified(), achieved, I.loss(achieved), 16, label)


def test_the_checked_kicks_choose_and_the_shipped_robot_always_reaches_the_final():
    paper_like = _checked("scan #2", [0, 0.05, 0.1, 0.3, 0.75, 0.85, 0.3, 0, 0, 0])
    start_scores = _checked("scan #1", [0, 0.3, 0.1, 0.3, 0.75, 0.85, 0.3, 0, 0, 0])
    flat = _checked("shipped", [0.4, 0.7, 1, 1, 1, 1, 1, 0.9, 0.5, 0], (1.0, 1.0))
    wide = _checked("scan #3", [0, 0, 0.1, 0.8, 0.85, 0.8, 0.75, 0, 0, 0])
    ranking = I.choose([flat, start_scores, wide, paper_like])
    assert [c.label for c in ranking] == ["scan #2", "scan #1", "scan #3", "shipped"]
    final = I.finalists_of([flat, start_scores, wide, paper_like], 2)
    assert [c.label for c in final] == ["scan #2", "scan #1", "shipped"]
    assert [c.label for c in I.finalists_of([flat, paper_like], 1)] == ["scan #2", "shipped"]
    assert [c.label for c in I.finalists_of([flat, paper_like], 2)] == ["scan #2", "shipped"]
    with pytest.raises(ValueError, match="finalists"):
        I.finalists_of([flat], 0)


@pytest.mark.slow
@pytest.mark.physics
@pytest.mark.timeout(1800)  # 240 kicks: about a minute on a free core, much more on a busy machine
def test_kicking_the_identified_robot_gives_the_papers_shape():
    """Section VI's targets, kicking the physics robot itself: 80 seeded kicks from the start, 40 from +3 and +4.

    (Every position's rate is checked on the shipped fixed-ball table, which kicked the physics env
    40 times from each: tests/test_kick_table.py.)
    """
    achieved = I.verify(I.identified(), kicks=40, seed=0, positions=[0, 3, 4], progress=False, start_kicks=80)
    assert achieved.start_rate <= 0.15  # the kick from the start does not score
    assert achieved.best_moves in (3, 4)
    assert 0.70 <= achieved.best_rate <= 0.95
    assert 0.65 <= achieved.second_rate < achieved.best_rate  # the paper: 75 %
    assert max(achieved.shifted_rates) < achieved.best_rate  # the ball 4 mm either way lowers it


@pytest.mark.slow
@pytest.mark.physics
@pytest.mark.timeout(900)
def test_a_small_scan_search_and_report_run_end_to_end():
    """The fit's pipeline on a tiny grid: scan the physics robot, search, predict the band, report."""
    scan = I.response_scan(0.010, 0.146, offsets_mm=[0.0, 20.0, 40.0], yaws_rad=[0.0], laterals_m=[0.0],
                           progress=False)
    assert scan.goals.shape == (3, 1, 1) and set(np.unique(scan.goals)) <= {0.0, 1.0}
    assert scan.workspace_mm == pytest.approx((142.0, 178.0))
    grid = {"feet_centre_y_m": [0.0, 0.008], "swing_lateral_spread": [0.002], "swing_yaw_spread": [0.026]}
    unknowns, predicted, score = I.search({0.010: scan}, grid, {"swing_speed_spread": 0.05,
                                                                 "strike_timing_spread": 0.01})
    unknowns.check()
    assert score >= 0.0 and len(predicted.rates) == 10  # the workspace's ten positions
    offsets, flags = I.predicted_band(scan, unknowns)
    assert len(offsets) == len(flags) > 0
    text = "\n".join(I.report_lines(unknowns, predicted))
    assert "start kick" in text and "paper: +3 or +4" in text and "not measured here" in text


@pytest.mark.slow
@pytest.mark.physics
@pytest.mark.timeout(900)
def test_scan_errors_and_noise_sources_measure_on_the_same_draws():
    """The diagnoses behind the fit: without noise every kick is the same; a source's column differs only by it."""
    shipped = I.identified()
    sources = I.goal_sources(shipped, 30.0, 4, kicks=3)
    assert set(sources) == set(I.NOISE_SOURCES) and sources["none"] in (0.0, 1.0)
    scan = I.response_scan(shipped.toe_corner_radius_m, shipped.start_foot_shift_m, offsets_mm=[10.0, 14.0, 18.0],
                           yaws_rad=[0.0], laterals_m=[0.0], progress=False)
    errors = I.scan_errors(scan, shipped, kicks=3, positions=[4])
    assert errors.positions == [4] and all(0 <= f <= 3 for f in errors.equivalence_flips + errors.timing_flips)
    assert abs(errors.from_position_mean[0] - errors.from_start[0]) <= errors.equivalence_flips[0] / 3 + 1e-12
    assert len(errors.lines()) == 2


def test_band_lines_name_each_offsets_best_position_from_the_table():
    from rldt_course.envs.kick_table import load_kick_table

    table = load_kick_table()
    text = "\n".join(I.band_lines(table))
    rates = np.nan_to_num(table.goal_rate(), nan=0.0).max(axis=1)
    for offset, rate in zip(table.offsets_mm, rates):
        assert f"{offset:g}: {rate:.2f} (" in text


def test_the_screen_kicks_the_shipped_robot_its_neighbours_and_each_proposal_once():
    shipped = I.identified()
    other = dataclasses.replace(shipped, toe_corner_radius_m=0.015, feet_centre_y_m=0.006)
    proposed = [(other, None, 0.01), (shipped, None, 0.02)]  # the scan may propose the shipped robot too
    candidates = I.screen_candidates(proposed, shipped)
    robots = [u for _, u in candidates]
    assert candidates[0] == ("shipped", shipped) and candidates[1] == ("scan #1", other)
    assert len(robots) == len(set(robots)) == 2 + 6  # three unknowns stepped both ways, all inside the ranges
