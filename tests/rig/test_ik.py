"""The paper's multi-constraint CCD: reach, pins, limits, unreachable goals, degenerate chains."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from conftest import random_rigs
from penpuppet.rig import Pose, forward, joint_positions, load_rig, solve_ik
from penpuppet.rig.reference import (
    chain_rig,
    pen_path,
    reference_residual,
    shadow_goals,
    singular_cases,
)


def test_a_chain_reaches_a_goal() -> None:
    rig = chain_rig(6)
    result = solve_ik(rig, rig.rest, {"j6": (2.0, 3.5)}, tolerance=1e-6)
    assert result.converged
    assert joint_positions(rig, result.pose)["j6"] == pytest.approx((2.0, 3.5), abs=1e-6)
    assert result.residual < 1e-6
    assert (result.pose.x, result.pose.y) == (0.0, 0.0)  # the root stays put


def test_paper_figure_3_independent_chains_stay_exactly_and_the_shared_one_holds() -> None:
    rig = load_rig("child")
    rest = joint_positions(rig, rig.rest)
    goal = (-40.0, 30.0)  # over the head: beyond the right arm's own reach
    arm_reach = rig.lengths[rig.index["elbow_r"]] + rig.lengths[rig.index["hand_r"]]
    shoulders = rest["shoulders"]
    assert math.dist(goal, shoulders) > arm_reach
    result = solve_ik(rig, rig.rest, {"hand_r": goal})
    after = joint_positions(rig, result.pose)
    assert result.converged
    # the legs share no link with the moved arm: bit for bit where they were
    for name in ("pelvis", "knee_l", "foot_l", "knee_r", "foot_r", "head"):
        assert after[name] == rest[name]
    # the shared link (neck -> shoulders) turned, and the other arm made up for it
    assert result.pose.angles[rig.index["shoulders"]] != rig.rest.angles[rig.index["shoulders"]]
    assert math.dist(after["hand_l"], rest["hand_l"]) < 1e-3 * rig.mean_link_length
    assert math.dist(after["hand_r"], goal) < 1e-3 * rig.mean_link_length


def test_released_effectors_are_free_to_move() -> None:
    rig = load_rig("child")
    rest = joint_positions(rig, rig.rest)
    goal = (rest["hand_r"][0] + 28, rest["hand_r"][1] + 64)
    result = solve_ik(rig, rig.rest, {"hand_r": goal}, pinned=["foot_l", "foot_r"])
    after = joint_positions(rig, result.pose)
    assert math.dist(after["hand_r"], goal) < 0.03
    # hand_l is not held: it swings with the shared link (a pinned one stays within 0.03;
    # the solver's preference for the smallest change keeps the swing small)
    assert math.dist(after["hand_l"], rest["hand_l"]) > 0.1
    for k in ("elbow_l", "hand_l"):
        assert result.pose.angles[rig.index[k]] == rig.rest.angles[rig.index[k]]


def test_several_targets_at_once() -> None:
    rig = load_rig("dog")
    rest = joint_positions(rig, rig.rest)
    targets = {
        "paw_fl": (rest["paw_fl"][0] + 12, rest["paw_fl"][1] + 8),
        "tail_tip": (rest["tail_tip"][0] - 5, rest["tail_tip"][1] - 12),
    }
    result = solve_ik(rig, rig.rest, targets)
    assert result.converged
    after = joint_positions(rig, result.pose)
    for name, goal in targets.items():
        assert math.dist(after[name], goal) < 0.03


def test_a_straight_chain_bends_for_a_goal_on_its_own_line() -> None:
    rig = chain_rig(4)
    result = solve_ik(rig, rig.rest, {"j4": (2.0, 0.0)}, tolerance=1e-4)
    assert result.converged
    assert joint_positions(rig, result.pose)["j4"] == pytest.approx((2.0, 0.0), abs=1e-4)


def test_an_unreachable_goal_gives_the_best_reach_and_no_nan() -> None:
    rig = chain_rig(4)
    for goal in [(20.0, 5.0), (-9.0, -9.0), (40.0, 0.0)]:
        result = solve_ik(rig, rig.rest, {"j4": goal})
        assert result.pose.is_finite() and not result.converged
        tip = np.array(joint_positions(rig, result.pose)["j4"])
        direction = np.array(goal) / np.linalg.norm(goal)
        assert tip == pytest.approx(4.0 * direction, abs=2e-3)
        assert result.residual == pytest.approx(np.linalg.norm(goal) - 4.0, abs=2e-3)


def test_a_goal_on_the_pivot_and_a_zero_iteration_cap_are_harmless() -> None:
    rig = chain_rig(3)
    result = solve_ik(rig, rig.rest, {"j3": (0.0, 0.0)})
    assert result.pose.is_finite()
    assert math.dist(joint_positions(rig, result.pose)["j3"], (0.0, 0.0)) < 0.01
    same = solve_ik(rig, rig.rest, {"j3": (1.0, 1.0)}, max_iterations=0)
    assert same.pose == rig.rest and same.iterations == 0


def test_bad_requests_are_refused_clearly() -> None:
    rig = load_rig("child")
    with pytest.raises(ValueError, match="unknown joint 'paw'"):
        solve_ik(rig, rig.rest, {"paw": (0, 0)})
    with pytest.raises(ValueError, match="'neck' is the root"):
        solve_ik(rig, rig.rest, {"neck": (0, 0)})
    with pytest.raises(ValueError, match="not a finite point"):
        solve_ik(rig, rig.rest, {"hand_l": (math.nan, 0)})
    with pytest.raises(ValueError, match="no IK target"):
        solve_ik(rig, rig.rest, {})


def test_limits_hold_at_every_solve_of_a_drag() -> None:
    rig = load_rig("shadow")
    hand = joint_positions(rig, rig.rest)["hand_f"]
    pose = rig.rest
    for point in pen_path((hand[0] + 10, hand[1] + 20), 40.0, 200):
        pose = solve_ik(rig, pose, {"hand_f": point}).pose
        for j, lim in enumerate(rig.limits):
            if lim is not None:
                assert lim[0] <= pose.angles[j] <= lim[1]


def test_a_drag_is_continuous_even_through_unreachable_goals() -> None:
    rig = load_rig("child")
    hand = joint_positions(rig, rig.rest)["hand_l"]
    # a circle that leaves the arm's reach and comes back, in small pen steps
    path = pen_path((hand[0] - 20, hand[1] + 30), 70.0, 1500)
    pose = solve_ik(rig, rig.rest, {"hand_l": path[0]}).pose
    previous = pose.values
    for point in path[1:]:
        pose = solve_ik(rig, pose, {"hand_l": point}).pose
        assert pose.is_finite()
        jump = np.max(np.abs(pose.values[2:] - previous[2:]))
        assert jump < 0.35, f"angles jumped by {jump:.2f} rad at {point}"
        previous = pose.values


def test_solving_is_deterministic() -> None:
    rig = load_rig("dog")
    a = solve_ik(rig, rig.rest, {"paw_hr": (-30.0, -30.0)})
    b = solve_ik(rig, rig.rest, {"paw_hr": (-30.0, -30.0)})
    assert a.pose == b.pose and a.iterations == b.iterations


# -- properties over random rigs --------------------------------------------------------------


def _effectors(rig) -> list[int]:
    return [rig.index[e] for e in rig.effector_names]


def _exclusive_chain(rig, e: int) -> list[int]:
    """Joints on e's path whose link moves e and no other effector."""
    others = set(_effectors(rig)) - {e}
    chain = []
    for j in rig.path_to_root(e)[:-1]:
        if others & set(rig.descendants(j)):
            break
        chain.append(j)
    return chain


@given(random_rigs(limits=True), st.data())
def test_any_goal_keeps_limits_finite_and_never_worsens(rig, data) -> None:
    effectors = _effectors(rig)
    e = data.draw(st.sampled_from(effectors))
    goal = (data.draw(st.floats(-40, 40)), data.draw(st.floats(-40, 40)))
    start = rig.rest
    before = joint_positions(rig, start)
    result = solve_ik(rig, start, {rig.joint_names[e]: goal})
    assert result.pose.is_finite()
    for j, lim in enumerate(rig.limits):
        if lim is not None:
            assert lim[0] - 1e-12 <= result.pose.angles[j] <= lim[1] + 1e-12
    start_error = math.dist(before[rig.joint_names[e]], goal)
    assert result.residual <= start_error + 1e-9
    # pins that share no link with the moved effector have not moved at all
    after = joint_positions(rig, result.pose)
    moved_path = set(rig.path_to_root(e)[:-1])
    for k in effectors:
        if k != e and not moved_path & set(rig.path_to_root(k)[:-1]):
            assert after[rig.joint_names[k]] == before[rig.joint_names[k]]


@given(random_rigs(), st.data())
def test_reachable_goals_are_reached_with_the_pins_held(rig, data) -> None:
    effectors = _effectors(rig)
    e = data.draw(st.sampled_from(effectors))
    chain = _exclusive_chain(rig, e)
    assume(chain)
    start = Pose.from_parts(0.0, 0.0, [data.draw(st.floats(-math.pi, math.pi)) for _ in rig.joints])
    # a goal the effector's own chain can reach from where the pins hold everything else
    values = start.values.copy()
    for j in chain:
        values[2 + j] += data.draw(st.floats(-2.0, 2.0))
    goal_pose = Pose(values)
    goal = tuple(forward(rig, goal_pose)[e])
    # CCD crawls (sublinearly) onto goals at the very rim of a chain's reach: keep off it.
    # (One link always has its goal on its circle, and one CCD step reaches it exactly.)
    if len(chain) > 1:
        base = forward(rig, start)[rig.parent[chain[-1]]]
        links = [rig.lengths[j] for j in chain]
        far, near = sum(links), max(0.0, 2 * max(links) - sum(links))
        d = math.dist(goal, base)
        assume(near + 0.02 * far < d < 0.98 * far)
    before = joint_positions(rig, start)
    tol = 1e-3 * rig.mean_link_length
    result = solve_ik(rig, start, {rig.joint_names[e]: goal}, max_iterations=2000)
    after = joint_positions(rig, result.pose)
    assert result.converged, result
    assert math.dist(after[rig.joint_names[e]], goal) < tol
    for k in effectors:
        if k != e:
            assert math.dist(after[rig.joint_names[k]], before[rig.joint_names[k]]) < tol


# -- the solver reaches what is reachable (issue #14) ---------------------------------------


def test_a_joint_at_its_limit_lets_the_rest_of_the_chain_turn() -> None:
    rig = load_rig("shadow")  # CCD alone stalled here with hand_f held at its -65 degree limit
    result = solve_ik(rig, rig.rest, {"hand_f": (14.29, -26.19)})
    assert result.converged, result.residual
    for j, lim in enumerate(rig.limits):
        if lim is not None:
            assert lim[0] - 1e-9 <= result.pose.angles[j] <= lim[1] + 1e-9


@pytest.mark.parametrize("case", range(12))
def test_a_straight_chain_with_its_goal_on_its_own_line_is_bent_to_reach(case: int) -> None:
    rig, goal = singular_cases()[case]
    result = solve_ik(rig, rig.rest, goal)
    assert result.converged, (rig.name, goal, result.residual)
    ((name, point),) = goal.items()
    assert math.dist(joint_positions(rig, result.pose)[name], point) <= result.residual + 1e-12


def test_a_long_chain_bends_evenly_instead_of_folding_at_its_tip() -> None:
    rig = load_rig("snake")
    result = solve_ik(rig, rig.rest, {"tail": (-100.0, 60.0)})
    assert result.converged
    change = np.degrees(np.abs(result.pose.angles - rig.rest.angles))
    assert change.max() < 20.0, change.round(1)  # it was a 150-degree zig-zag at the tail


def test_random_reachable_goals_on_a_rig_with_limits_are_solved() -> None:
    rig = load_rig("shadow")
    cases = shadow_goals(200, seed=7)
    missed = [t for t, pins in cases if not solve_ik(rig, rig.rest, t, pinned=pins).converged]
    assert len(missed) <= 1, missed  # the bench's ik_limited_success: at least 0.995


def test_an_unreachable_goal_ends_at_the_nearest_point_bounded_least_squares_finds() -> None:
    pytest.importorskip("scipy")
    rig = load_rig("shadow")
    for goal in ((400.0, 0.0), (0.0, -300.0), (-60.0, 90.0)):
        pins = [e for e in rig.effector_names if e != "hand_f"]
        ours = solve_ik(rig, rig.rest, {"hand_f": goal}, pinned=pins)
        assert not ours.converged
        assert ours.residual <= reference_residual(rig, {"hand_f": goal}, pins) + 1e-3


def test_the_reference_solvers_jacobian_is_the_finite_differences_one() -> None:
    """scipy's least squares is given the exact Jacobian (a point below a joint moves at right
    angles to the line from that joint's parent): here it is held to central differences."""
    from scipy.optimize._numdiff import approx_derivative

    from penpuppet.rig.reference import reference_problem

    rig = load_rig("shadow")
    p = reference_problem(rig, {"hand_f": (14.0, -26.0)}, ["hand_b", "foot_f"])
    x = p.x0 + np.linspace(-0.3, 0.4, len(p.x0))
    exact = p.jacobian(x)
    numeric = approx_derivative(p.residuals, x, method="3-point")
    assert exact.shape == numeric.shape == (6, len(rig.joints) - 1)
    assert np.abs(exact).max() > 1.0
    assert np.allclose(exact, numeric, atol=1e-5)
