"""The mock gripper's simulation without ROS: waypoints, bounded speed, the ideal cable."""

import numpy as np
import pytest
from scope_ros.core import shapes
from scope_ros.core.shapes import shape_at
from scope_ros.sim import tasks
from scope_ros.sim.gripper_sim import MockGripper, SIDES

pytestmark = pytest.mark.numeric

STEP_NS = 100_000_000

UPRIGHT = [0.0, 0.0, 0.0, 1.0]
"""A gripper's orientation unturned (x, y, z, w)."""


def plan_and_sim(max_speed=10.0):
    # A plan that moves the cable without changing its length: the ideal cable takes each
    # shape as it is.
    start, _ = tasks.task('QSW->HSW')
    trajectory = start + np.arange(5)[:, None, None] * np.array([0.01, 0.02])
    sim = MockGripper(start, max_speed)
    return trajectory, sim


def send(sim, trajectory, k, stamp_ns=0):
    for j, side in enumerate(SIDES):
        node = 0 if j == 0 else -1
        sim.add_waypoint(side, trajectory[k, node], UPRIGHT, stamp_ns + k * STEP_NS)


def test_shape_at_interpolates_between_steps():
    trajectory = np.arange(3 * 2 * 2, dtype=float).reshape(3, 2, 2)
    np.testing.assert_allclose(shape_at(trajectory, 0.5), 0.5 * (trajectory[0] + trajectory[1]))
    bent = trajectory ** 2          # not linear in the step: only its two neighbours give it
    np.testing.assert_allclose(shape_at(bent, 0.7), 0.3 * bent[0] + 0.7 * bent[1])
    np.testing.assert_allclose(shape_at(trajectory, 2.0), trajectory[2])
    np.testing.assert_allclose(shape_at(trajectory, 9.0), trajectory[2])


def test_the_ideal_cable_follows_the_plan_to_its_last_step():
    trajectory, sim = plan_and_sim()
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    for k in range(5):
        send(sim, trajectory, k)
        sim.advance(0.1)
    np.testing.assert_allclose(sim.shape, trajectory[-1], atol=1e-12)
    assert sim.progress == 4


def test_grippers_move_at_their_bounded_speed_and_the_cable_keeps_pace():
    trajectory, sim = plan_and_sim(max_speed=0.01)
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    send(sim, trajectory, 1)
    before = sim.grippers[SIDES[1]].position.copy()
    sim.advance(1.0)
    moved = np.linalg.norm(sim.grippers[SIDES[1]].position - before)
    assert moved == pytest.approx(0.01)
    # Each gripper covered 1 cm of its way to step 1; the cable keeps pace with the slower.
    ways = np.linalg.norm(trajectory[1, [0, -1]] - trajectory[0, [0, -1]], axis=1)
    fraction = 0.01 / ways.max()
    assert 0.0 < fraction < 1.0 and sim.progress == pytest.approx(fraction, rel=1e-12)
    np.testing.assert_allclose(sim.shape, (1 - fraction) * trajectory[0]
                               + fraction * trajectory[1], rtol=0, atol=1e-12)
    # Where the two grippers have different ways to go, the cable keeps pace with the slower.
    trajectory, sim = plan_and_sim(max_speed=0.01)
    trajectory[1:, -1] += [0.01, 0.0]
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    send(sim, trajectory, 1)
    sim.advance(1.0)
    ways = np.linalg.norm(trajectory[1, [0, -1]] - trajectory[0, [0, -1]], axis=1)
    assert ways[1] > ways[0] and sim.progress == pytest.approx(0.01 / ways[1], rel=1e-12)


def test_the_ideal_cable_keeps_its_length_where_the_plan_compresses_it():
    start, target = tasks.task('QSW->HSW')
    trajectory = shapes.linear_interpolation(start, target, 5)
    assert shapes.length(trajectory[2]) < shapes.length(start) - 0.01      # 1.5 % short
    sim = MockGripper(start, 10.0)
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    for k in range(3):
        send(sim, trajectory, k)
        sim.advance(0.1)
    # The planned shape, held at the cable's length: same ends, same shape along the chord.
    planned = trajectory[2]
    np.testing.assert_array_equal(sim.shape[[0, -1]], planned[[0, -1]])
    assert shapes.length(sim.shape) == pytest.approx(shapes.length(start), rel=1e-12)
    chord = planned[-1] - planned[0]
    np.testing.assert_allclose(sim.shape @ chord, planned @ chord, rtol=0, atol=1e-15)


@pytest.mark.parametrize('dimension', (2, 3))
def test_a_shape_flattened_across_its_chord_gets_its_length_back(dimension):
    # Scaling the offsets across the chord by 0.3 and asking for the old length must give the
    # old shape back: the factor that does it is unique.
    rng = np.random.default_rng(dimension)
    for _ in range(20):
        shape = np.cumsum(rng.normal(0.0, 0.05, (12, dimension)), axis=0)
        chord = (shape[-1] - shape[0]) / np.linalg.norm(shape[-1] - shape[0])
        along = shape[0] + np.outer((shape - shape[0]) @ chord, chord)
        flat = along + 0.3 * (shape - along)
        assert shapes.length(flat) < shapes.length(shape)
        np.testing.assert_allclose(shapes.at_length(flat, shapes.length(shape)), shape,
                                   rtol=0, atol=1e-12)


def test_a_shape_with_no_bend_or_already_too_long_is_kept():
    straight = np.column_stack([np.linspace(0.0, 1.0, 5), np.zeros(5)])
    np.testing.assert_array_equal(shapes.at_length(straight, 2.0), straight)
    zigzag = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [2.0, 0.0], [2.0, 0.1]])
    np.testing.assert_array_equal(shapes.at_length(zigzag, 2.0), zigzag)


def test_waypoints_wait_for_their_plan_and_stale_ones_are_dropped():
    trajectory, sim = plan_and_sim()
    send(sim, trajectory, 2, stamp_ns=10 * STEP_NS)     # arrives before its plan
    sim.advance(0.1)
    np.testing.assert_allclose(sim.shape, trajectory[0])
    sim.set_plan(trajectory, 10 * STEP_NS, np.arange(5) * 0.1)
    send(sim, trajectory, 4, stamp_ns=0)                 # from an older plan: ignored
    sim.advance(0.1)
    assert sim.progress == 2
    np.testing.assert_allclose(sim.shape, trajectory[2])
    # Dropped, not kept waiting: the next waypoint of this plan is followed.
    send(sim, trajectory, 3, stamp_ns=10 * STEP_NS)
    sim.advance(0.1)
    assert sim.progress == 3
    np.testing.assert_allclose(sim.shape, trajectory[3])


def test_a_plan_for_another_cable_is_refused():
    trajectory, sim = plan_and_sim()
    with pytest.raises(ValueError, match='does not match the cable'):
        sim.set_plan(trajectory[:, :10], 0, np.arange(5) * 0.1)


def test_a_waypoint_outside_the_workspace_is_clamped_with_a_warning():
    trajectory, _ = plan_and_sim()
    sim = MockGripper(trajectory[0], 10.0, workspace=[[-1.0, 0.7], [-1.0, 1.0]])
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    for k in range(5):
        send(sim, trajectory, k)
        sim.advance(0.1)
    right = sim.grippers[SIDES[1]].position
    assert trajectory[-1, -1, 0] > 0.7 and right[0] == 0.7       # the target was out of reach
    assert any('right_gripper waypoint' in w and 'outside the workspace' in w
               for w in sim.warnings)


def test_a_waypoint_beyond_the_speed_limit_is_followed_at_the_limit_with_a_warning():
    trajectory, sim = plan_and_sim(max_speed=0.05)
    sim.set_plan(trajectory, 0, np.arange(5) * 0.1)
    send(sim, trajectory, 0)
    sim.advance(0.1)
    assert sim.warnings == []
    send(sim, trajectory, 1)
    before = sim.grippers[SIDES[1]].position.copy()
    sim.advance(0.1)
    assert np.linalg.norm(sim.grippers[SIDES[1]].position - before) == pytest.approx(0.005)
    assert any('right_gripper waypoint 1 needs' in w and 'beyond max_speed 0.050' in w
               for w in sim.warnings)
