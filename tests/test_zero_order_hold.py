"""The zero-order hold of commands and hinge targets: the step after a jump kicks with the mean of the forces under
the old and the new values (half of them from rest), which keeps the time step second order under a controller's
piecewise-constant outputs; without it, every jump costs an error of the order of the step."""

import numpy as np
import pytest

from tests.test_muscles import _pair_hinge, no_gravity, wrench
from tests.test_timestep import pair
from warp_animats.water import Water
from warp_animats.world import World


def _muscle_pair(device, hold, water=None):
    bodies, hinges, muscles = _pair_hinge()
    return World(bodies, hinges, muscles=muscles, command_count=1, water=water, device=device, zero_order_hold=hold)


def _tensions_at(world, s):
    """The wrench and tensions with the command ``s`` before and now (no jump)."""
    world.control.command_prev.assign(np.array([s], dtype=np.float32))
    world.control.command.assign(np.array([s], dtype=np.float32))
    return wrench(world), world.muscles.muscle_force.numpy().copy()


def test_after_a_jump_the_muscles_pull_with_the_mean_of_both_tensions_and_from_rest_with_half(device):
    world = no_gravity(_muscle_pair(device, hold=True))
    world.state.body_qd.assign(np.array([[0.0, 0.0, 0.3, 0.01, -0.02, 0.0], [0.0] * 6], dtype=np.float32))
    f_old, t_old = _tensions_at(world, 0.2)
    f_new, t_new = _tensions_at(world, 0.9)
    assert np.abs(t_new - t_old).min() > 0.1  # the jump changes both tensions (N)
    world.control.command_prev.assign(np.array([0.2], dtype=np.float32))
    # float32: the wrench is a difference of the two muscles' pulls, each rounded to ~1e-7 of its tension
    tol = 1e-6 * np.abs(np.concatenate([t_old, t_new])).max()
    np.testing.assert_allclose(wrench(world), 0.5 * (f_old + f_new), rtol=0, atol=tol)
    np.testing.assert_allclose(world.muscles.muscle_force.numpy(), 0.5 * (t_old + t_new), rtol=1e-6)
    world.control.hold()  # held at rest before this step
    np.testing.assert_allclose(wrench(world), 0.5 * f_new, rtol=0, atol=tol)
    # without the hold a world kicks with the command it finds
    plain = no_gravity(_muscle_pair(device, hold=False))
    plain.state.body_qd.assign(world.state.body_qd.numpy())
    plain.set_commands([0.9])
    np.testing.assert_array_equal(wrench(plain), f_new)
    assert plain.control.command_prev is None
    with pytest.raises(ValueError, match="zero-order hold"):
        plain.control.hold()


def test_a_step_stores_what_it_kicked_with(device):
    world = _muscle_pair(device, hold=True, water=Water())
    world.set_commands([0.7])
    world.step(1e-3)
    np.testing.assert_array_equal(world.control.command_prev.numpy(), [np.float32(0.7)])
    world.control.hold()
    world.step(1e-3)
    np.testing.assert_array_equal(world.control.command_prev.numpy(), [np.float32(0.7)])


def _square_wave(world, put, values, dt, seconds=0.2, period=0.01):
    """The hinge angle at the end of every ``period`` of ``world`` whose control ``put(world, v)`` switches between
    the two ``values`` every ``period`` (held in between, as a controller's output)."""
    per = round(period / dt)
    angles = []
    for n in range(round(seconds / dt)):
        if n % per == 0:
            put(world, values[(n // per) % 2])
        world.step(dt)
        if (n + 1) % per == 0:
            angles.append(world.hinge_angles()[0, 0])
    return np.array(angles, dtype=np.float64)


def _square_wave_muscles(dt, device, hold):
    """A muscle pair in water whose command switches between 0.9 and 0.1."""
    world = _muscle_pair(device, hold, water=Water())
    return _square_wave(world, lambda w, v: w.set_commands([v]), (0.9, 0.1), dt)


def test_muscles_under_a_square_wave_converge_at_second_order_with_the_hold_and_first_without(device):
    # the pair swings up to 0.38 rad; the command jumps 20 times
    dts = [2e-3, 1e-3, 5e-4]
    for hold in (True, False):
        ref = _square_wave_muscles(dts[-1] / 8, device, hold)
        err = [np.abs(_square_wave_muscles(dt, device, hold) - ref).max() for dt in dts]
        ratios = [err[0] / err[1], err[1] / err[2]]
        # measured: with the hold 8.2e-3, 2.1e-3, 5.6e-4 rad (ratios 3.9, 3.8); without 4.1e-2, 2.0e-2, 9.1e-3
        # (2.1, 2.2), 5 times the error at 2 ms. 3 separates the two orders
        if hold:
            assert min(ratios) > 3.0, (err, ratios)
        else:
            assert max(ratios) < 3.0, (err, ratios)


def _held_target(dt, device, hold):
    """A pair following a target of +-0.3 rad through an explicit PD drive in water."""
    world = pair(device, water=Water(), drive_ke=0.02, drive_kd=5e-5)
    if hold:  # the same world with a held control
        world.control = world.model.control(0, zero_order_hold=True)

    def put(w, v):
        w.control.hinge_target.assign(np.array([v], dtype=np.float32))

    return _square_wave(world, put, (0.3, -0.3), dt)


def test_an_explicit_drive_under_a_held_target_converges_at_second_order_with_the_hold(device):
    dts = [2e-3, 1e-3, 5e-4]
    err = {}
    for hold in (True, False):
        ref = _held_target(dts[-1] / 8, device, hold)
        err[hold] = [np.abs(_held_target(dt, device, hold) - ref).max() for dt in dts]
    ratios = [err[True][0] / err[True][1], err[True][1] / err[True][2]]
    # measured: with the hold 1.9e-2, 5.3e-3, 1.3e-3 rad (ratios 3.6, 4.2); without 8.5e-2, 4.0e-2, 1.8e-2 (2.1,
    # 2.2). The drive's stiffness rings at 222 rad/s (0.44 rad a step at 2 ms)
    assert min(ratios) > 3.0, (err, ratios)
    assert err[False][0] > 3.0 * err[True][0], err


def test_an_episode_starts_from_rest_with_a_half_kick(device):
    # the fish's first control step (20 ms) under commands 0.2 / 0.8 (no hinge reaches its limit): second order in
    # the step only if the forces before t = 0 count as nothing (the animat held at rest) and the first kick is
    # half of the muscles' pull
    from warp_animats.rollout import Evaluator
    from warp_animats.run import scene_with_episode, scene_with_step_divided
    from warp_animats.scene import load_scene

    scene = scene_with_episode(load_scene("plate_fish"), 0.02)
    angles = []
    for k in (1, 2, 4, 64):
        ev = Evaluator(scene_with_step_divided(scene, k), capacity=1, device=device)
        res = ev.evaluate_open_loop(lambda t: np.array([[0.2, 0.8, 0.2]]), record=[0])
        angles.append(res.recording.hinge_q[-1, 0].astype(np.float64))
        assert np.isnan(ev.world.control.command_prev.numpy()).sum() == 0  # the steps stored their commands
    err = [np.abs(a - angles[-1]).max() for a in angles[:-1]]
    # measured: 2.5e-2, 6.6e-3, 1.7e-3 rad (ratios 3.8, 3.9); with a full first kick 0.12, 4.9e-2, 2.2e-2 (2.5,
    # 2.2)
    assert err[0] / err[1] > 3.0 and err[1] / err[2] > 3.0, err
