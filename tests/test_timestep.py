"""The time step: explicit hinge torques (springs, soft end stops) against closed forms, the stability check of the
explicit torques, the twist history behind the second-order forces (and when it is dropped), and the convergence
order it buys on a free plate in water and on a hinged pair."""

import math
import re

import numpy as np
import pytest

from tests.water_reference import rotate
from warp_animats import mesh, physics
from warp_animats.water import Water
from warp_animats.world import World

PLATE = mesh.box((0.04, 0.005, 0.03), segments=2)  # 6 g at density 1000
ANCHOR = np.array([-0.02, 0.0, 0.0])
# reduced inertia about z of two equal plates: half of one plate's m (a^2 + b^2) / 12
INERTIA = 0.5 * 1000.0 * 0.04 * 0.005 * 0.03 * (0.04**2 + 0.005**2) / 12.0
DT = 1.0 / 600.0


def pair(device, water=None, **hinge):
    """Two plates 0.04 m apart on x, hinged about z at x = -0.02 (parent 0, child 1)."""
    bodies = [physics.BodyDef("a", PLATE, 1000.0), physics.BodyDef("b", PLATE, 1000.0, position=(-0.04, 0.0, 0.0))]
    hinges = [physics.HingeDef("j", 0, 1, anchor=tuple(ANCHOR), axis=(0.0, 0.0, 1.0), **hinge)]
    return World(bodies, hinges, water=water, device=device)


def qmul(a, b):
    (ax, ay, az, aw), (bx, by, bz, bw) = a, b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def pose(state, theta, tilt=(0.0, 0.0, 0.0, 1.0)):
    """The rest pose with the child turned by ``theta`` about the hinge, then all of it turned by ``tilt``."""
    q = state.body_q.numpy().astype(np.float64)
    c, s = math.cos(theta), math.sin(theta)
    rel = q[1, :3] - ANCHOR
    q[1, :3] = ANCHOR + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1], rel[2]])
    q[1, 3:] = [0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)]
    for b in range(2):
        q[b, :3] = rotate(tilt, q[b, :3])
        q[b, 3:] = qmul(tilt, q[b, 3:])
    state.body_q.assign(q.astype(np.float32))


def hinge_wrench(world):
    """``body_f`` with the hinge torques of ``world.state`` alone, float64 [2, 6] (torque, force)."""
    state = world.state
    world.reset_history()  # the stop damping sees body_qd as assigned
    state.body_f.zero_()
    parts = world.physics.parts(state, world.next_state, world.control, DT)
    for launch in parts["force_velocity"] + parts["hinge_torques"]:
        launch.launch()
    return state.body_f.numpy().astype(np.float64)


def add_ramped_wrench(world, dt, wrench, duration=0.1):
    """A force term: ``wrench`` [bodies, 6] times ``sin^2(pi t / duration)`` for ``t < duration`` (the step's start).

    A start from rest under a force that rises from zero with zero slope: the symplectic Euler velocity is the
    mid-step one, and an initial state given as a twist at t = 0 is off by half a step's acceleration, a first-order
    error that would hide the scheme's order.
    """
    wrench = np.asarray(wrench, dtype=np.float32)
    steps = [0]

    def term(state):
        t = steps[0] * dt
        steps[0] += 1
        if t < duration:
            f = state.body_f.numpy()
            f[: len(wrench)] += math.sin(math.pi * t / duration) ** 2 * wrench
            state.body_f.assign(f)

    world.force_terms.append(term)


TILT = np.array([0.3, -0.2, 0.1, 0.9]) / np.linalg.norm([0.3, -0.2, 0.1, 0.9])


@pytest.mark.parametrize(
    "theta, target, tilt",
    [(0.1, 0.25, (0, 0, 0, 1)), (0.0, -0.3, (0, 0, 0, 1)), (-0.2, 0.8, (0, 0, 0, 1)), (0.1, 0.25, tuple(TILT))],
)
def test_hinge_spring_is_a_couple_k_times_target_minus_angle(theta, target, tilt, device):
    k, upper = 0.02, 0.5
    world = pair(device, drive_ke=k, limit_lower=-upper, limit_upper=upper)
    pose(world.state, theta, tilt)
    world.control.hinge_target.assign([target])
    f = hinge_wrench(world)
    tau = k * (min(target, upper) - theta) * rotate(tilt, np.array([0.0, 0.0, 1.0]))  # target clamped to the limit
    # the angle is read from float32 quaternions (~1e-7 rad): k times that, well under 1e-8 N m
    np.testing.assert_allclose(f[1, :3], tau, rtol=0, atol=1e-8)
    np.testing.assert_allclose(f[0, :3], -tau, rtol=0, atol=1e-8)
    assert np.all(f[:, 3:] == 0.0)  # a pure couple: no force


@pytest.mark.parametrize("rate", [0.0, 2.0, -5.0])
def test_hinge_damping_is_a_couple_minus_kd_times_the_hinge_rate(rate, device):
    k, kd, theta, target = 0.02, 3e-5, 0.1, 0.25
    world = pair(device, drive_ke=k, drive_kd=kd)
    pose(world.state, theta)
    qd = np.zeros((2, 6), dtype=np.float32)
    qd[0, 2], qd[1, 2] = 0.5, 0.5 + rate  # the parent turns too: only the relative rate is damped
    world.state.body_qd.assign(qd)
    world.control.hinge_target.assign([target])
    f = hinge_wrench(world)
    tau = k * (target - theta) - kd * rate
    # the angle is read from float32 quaternions (~1e-7 rad): k times that, well under 1e-8 N m
    np.testing.assert_allclose(f[1, :3], [0.0, 0.0, tau], rtol=0, atol=1e-8)
    np.testing.assert_allclose(f[0, :3], [0.0, 0.0, -tau], rtol=0, atol=1e-8)
    assert np.all(f[:, 3:] == 0.0)  # a pure couple: no force


@pytest.mark.parametrize("side", [1, -1])
def test_soft_stop_pushes_back_and_never_pulls(side, device):
    ke, kd, limit = 0.05, 1e-3, 0.3
    world = pair(device, limit_lower=-limit, limit_upper=limit, limit_ke=ke, limit_kd=kd)

    def stop(theta, rate):
        """Torque on the child about the axis, positive into the stop, at ``side * theta``, ``side * rate``."""
        pose(world.state, side * theta)
        qd = np.zeros((2, 6), dtype=np.float32)
        qd[1, 2] = side * rate
        world.state.body_qd.assign(qd)
        f = hinge_wrench(world)
        assert np.all(f[:, 3:] == 0.0) and np.all(f[0, :3] == -f[1, :3]) and np.all(f[:, :2] == 0.0)
        return side * f[1, 2]

    spring = ke * (limit - 0.35)  # 0.05 rad into the stop
    # theta - limit = 0.05 from float32 quaternions (~1e-7 rad): relative 2e-6 of the spring term
    assert stop(0.35, 0.0) == pytest.approx(spring, rel=1e-4)
    assert stop(0.35, 1.0) == pytest.approx(spring - kd, rel=1e-4)  # going deeper: the damping adds
    assert stop(0.35, -1.0) == pytest.approx(spring + kd, rel=1e-4)  # leaving slowly: still pushes, less
    assert stop(0.35, -5.0) == 0.0  # leaving fast: spring + damping would pull, and a stop never pulls
    assert stop(0.25, 5.0) == 0.0  # inside the limits: no stop, whatever the rate


def test_check_step_refuses_stiff_explicit_hinges_and_names_them(device):
    assert pair(device).model.hinge_inertia[0] == pytest.approx(INERTIA, rel=1e-6)
    k_max, kd_max = INERTIA / DT**2, 0.5 * INERTIA / DT  # dt sqrt(k / I) <= 1 and kd dt / I <= 0.5
    for hinge in (
        dict(drive_ke=1.1 * k_max),
        dict(limit_ke=1.1 * k_max),
        dict(drive_ke=0.6 * k_max, limit_ke=0.6 * k_max),  # spring and stop add up
        dict(limit_ke=0.1 * k_max, limit_kd=1.1 * kd_max),
        dict(drive_ke=0.1 * k_max, drive_kd=1.1 * kd_max),
        dict(drive_kd=0.6 * kd_max, limit_ke=0.1 * k_max, limit_kd=0.6 * kd_max),  # drive and stop damping add up
    ):
        with pytest.raises(ValueError, match=r"hinge 'j'.*too stiff"):
            pair(device, **hinge).model.check_step(DT)
    for hinge in (
        dict(drive_ke=0.9 * k_max),
        dict(drive_ke=0.45 * k_max, limit_ke=0.45 * k_max, limit_kd=0.9 * kd_max),
        dict(drive_ke=0.9 * k_max, drive_kd=0.9 * kd_max),
        dict(drive_ke=1000.0 * k_max, servo=True),  # the servo is a compliant constraint: stable at any stiffness
    ):
        pair(device, **hinge).model.check_step(DT)

    # the step it suggests is stable for spring and damping alike
    for hinge in (
        dict(drive_ke=2.0 * k_max),
        dict(drive_kd=2.0 * kd_max),
        dict(drive_ke=2 * k_max, drive_kd=3 * kd_max),
    ):
        with pytest.raises(ValueError) as err:
            pair(device, **hinge).model.check_step(DT)
        suggested = float(re.search(r"take a step <= ([0-9.e+-]+) s", str(err.value)).group(1))
        pair(device, **hinge).model.check_step(suggested)  # printed rounded down

    world = pair(device, drive_ke=0.5 * k_max)
    world.step(DT)
    q = world.state.body_q.numpy()
    with pytest.raises(ValueError, match=r"hinge 'j'.*too stiff"):
        world.step(2.0 * DT)
    np.testing.assert_array_equal(world.state.body_q.numpy(), q)  # refused before stepping


def _swim_free_plate(dt, device, seconds=0.3):
    world = World([physics.BodyDef("p", PLATE, 1000.0)], [], water=Water(), device=device)
    add_ramped_wrench(world, dt, [[2e-5, 1e-5, 5e-5, 0.0, 0.05, 0.01]])
    world.simulate(seconds, dt)
    return world.com_positions()[0, 0].astype(np.float64)


def test_free_plate_in_water_converges_at_second_order(device):
    # a neutrally buoyant plate pushed and spun for 0.1 s, then coasting to 0.3 s under quadratic drag (~4 cm)
    dts = [2e-3, 1e-3, 5e-4]
    ref = _swim_free_plate(dts[0] / 16, device)
    err = [np.linalg.norm(_swim_free_plate(dt, device) - ref) for dt in dts]
    # measured: 1.2e-5, 3.0e-6, 7.4e-7 m (ratios 4.0 and 4.0); with the drag at the step's own (mid-step) twist,
    # i.e. without the extrapolation, 2.2 and 2.4. 3 separates the two orders with margin on both sides. Only the
    # position: the orientation's errors shrink by 1.3-2 per halving here, as large as its float32 rounding (~6e-8 a
    # step, summed over the steps) and with warp.sim's gyroscopic term taken at the mid-step twist (first order)
    assert err[0] / err[1] > 3.0
    assert err[1] / err[2] > 3.0


def _bend_hinged_pair(dt, device, seconds=0.4):
    world = pair(device, water=Water(), drive_ke=0.004)
    tau = 2e-5  # a couple about the hinge: 5 mrad of static bend against the spring
    add_ramped_wrench(world, dt, [[0, 0, -tau, 0, 0, 0], [0, 0, tau, 0, 0, 0]])
    world.simulate(seconds, dt)
    return world.hinge_angles()[0, 0]


def test_hinge_spring_in_water_converges_at_second_order(device):
    # explicit spring, SHAKE lever arms and extrapolated drag together; the pair rings at up to sqrt(k / I) = 99
    # rad/s (dt 4 ms: 0.4 rad a step, within check_step's bound of 1)
    dts = [4e-3, 2e-3, 1e-3]
    ref = _bend_hinged_pair(dts[0] / 16, device)
    err = [abs(_bend_hinged_pair(dt, device) - ref) for dt in dts]
    # measured: 6.8e-4, 1.7e-4, 4.1e-5 rad (ratios 3.9 and 4.2); the same pair with servo=True (a compliant XPBD
    # constraint, backward Euler) is not even in its asymptotic range here (ratios 0.7 and 0.9). The angle's float32
    # noise (shifting the world by 1 mm) is ~1e-8 rad, far below these errors
    assert err[0] / err[1] > 3.0
    assert err[1] / err[2] > 3.0


def _follow_moving_target(dt, device, servo, seconds=0.3):
    """The hinge angle every 10 ms of a pair that follows a 4-Hz, 0.3-rad target through a PD drive in water."""
    world = pair(device, water=Water(), drive_ke=0.02, drive_kd=5e-5, servo=servo)
    angles, every = [], round(0.01 / dt)
    for n in range(round(seconds / dt)):
        # a target that moves smoothly (set at each step's start), so that no jump of it hides the order
        world.control.hinge_target.assign([0.3 * math.sin(2.0 * math.pi * 4.0 * n * dt)])
        world.step(dt)
        if (n + 1) % every == 0:
            angles.append(world.hinge_angles()[0, 0])
    return np.array(angles, dtype=np.float64)


def test_explicit_pd_drive_converges_at_second_order_and_the_compliant_servo_does_not(device):
    # the drive's stiffness rings at sqrt(k / I) = 222 rad/s (dt 2 ms: 0.44 rad a step); its damping is half of
    # check_step's bound at 2 ms
    dts = [2e-3, 1e-3, 5e-4]
    for servo in (False, True):
        ref = _follow_moving_target(dts[-1] / 8, device, servo)
        err = [np.abs(_follow_moving_target(dt, device, servo) - ref).max() for dt in dts]
        ratios = [err[0] / err[1], err[1] / err[2]]
        # measured: explicit 6.1e-4, 1.6e-4, 4.3e-5 rad (ratios 3.8, 3.8); the compliant servo (backward Euler,
        # whose numerical damping shrinks with the step) 2.1e-2, 1.1e-2, 5.3e-3 (1.9, 2.1): 35 times the error at
        # the same step. 3 separates the two orders
        if servo:
            assert max(ratios) < 3.0, (err, ratios)
        else:
            assert min(ratios) > 3.0, (err, ratios)


def _roll_and_coast(dt, device, seconds=0.5):
    world = pair(device, water=Water())
    add_ramped_wrench(world, dt, [[2e-5, 6e-6, 0, 0, 0, 0], [2e-5, -4e-6, 0, 0, 0, 0]])  # rolled about x, 0.1 s
    world.simulate(seconds, dt)
    return world.state.body_q.numpy()[0, 3:].astype(np.float64)


def test_the_angular_velocity_does_not_carry_the_rounding_of_the_orientation(device):
    # the pair rolls by ~43 deg and coasts; a step 16 times finer must land where the coarse one does. Measured:
    # 2.2e-4 apart (quaternion components; float32 rounding and the coarse step's second-order error). With the
    # angular velocity from the difference of the step's unit quaternions (eps / (dt / 2) a step, biased) they were
    # 7.9e-3 apart, and 7e-2 after 1 s; 2e-3 lies between with margin on both sides
    coarse = _roll_and_coast(1.25e-3, device)
    fine = _roll_and_coast(1.25e-3 / 16, device)
    assert abs(coarse[0]) > 0.3  # it did roll (x component 0.36)
    assert np.abs(coarse - fine).max() < 2e-3


def test_the_angular_velocity_makes_the_steps_turn(device):
    # XPBD's velocity is the pose change over the step; for the orientation: the angular velocity that, integrated
    # as warp.sim's integrator does (normalize(q + dt/2 [w, 0] q)), turns the start orientation into the end one.
    # The child spins at 100 rad/s about the hinge axis and 30 rad/s about x, against the hinge, so the projection
    # turns both bodies by ~0.025 rad about x while they spin (the x spin ends shared, 15 rad/s each)
    world = pair(device)
    world.state.body_qd.assign(np.array([[0, 0, 0, 0, 0, 0], [30.0, 0, 100.0, 0, 0, 0]], dtype=np.float32))
    q0 = world.state.body_q.numpy()[:, 3:].astype(np.float64)
    world.step(DT)
    q1 = world.state.body_q.numpy()[:, 3:].astype(np.float64)
    w1 = world.state.body_qd.numpy()[:, :3].astype(np.float64)
    assert abs(w1[0, 0]) > 5.0  # the parent was turned about x by the projection alone: it started at rest
    for b in range(2):
        turned = q0[b] + 0.5 * DT * qmul([*w1[b], 0.0], q0[b])
        turned /= np.linalg.norm(turned)
        # measured: 4e-8 (float32 rounding of unit quaternions); 0.2.0, which composed the corrections onto the
        # turn but added them to the velocity (leaving out their commutator with the spin), missed by 4e-4
        assert np.abs(turned - q1[b]).max() < 1e-6, b


def test_a_frog_with_stiff_short_muscles_stays_finite_under_bang_bang_commands(device):
    # the muscles at the corner of the reproduction's evolved ranges (k = 100 1/m, natural length 0.8 of the scene's)
    # under random 0/1 commands, at half the scene's 2.5 ms: the light foot and fin spin fast while the hinges
    # correct them hard. Measured: 0 of 16 copies fail (NaN or faster than 50 m/s) at 1.25 ms with the scene's direct
    # solve and implicit drag (and at 0.625 ms); at the scene's 2.5 ms 3 of 16 do (explicit drag: 15), the muscles'
    # explicit stiffness at 10x the scene's; 0.3.0's 8 Gauss-Seidel passes at 1.25 ms: 0; with 0.2.0's orientation
    # update (the corrections composed onto the turn, the velocity from their sum) 16 of 16 did
    import dataclasses

    from warp_animats.rollout import Evaluator
    from warp_animats.run import scene_with_episode
    from warp_animats.scene import load_scene

    scene = scene_with_episode(load_scene("frog"), 2.0)
    muscles = [dataclasses.replace(m, stiffness=100.0, rest_length_scale=0.8) for m in scene.muscles]
    sim = scene.simulation
    half = dataclasses.replace(sim, dt=sim.dt / 2, substeps=sim.substeps * 2)
    scene = dataclasses.replace(scene, muscles=tuple(muscles), simulation=half)
    n = 16
    ev = Evaluator(scene, capacity=n, device=device)
    steps = scene.simulation.control_steps
    commands = np.random.default_rng(0).integers(0, 2, size=(steps + 1, n, ev.shape.n_outputs)).astype(np.float32)
    res = ev.evaluate_open_loop(lambda t: commands[round(t / scene.simulation.control_dt)], count=n)
    assert res.failed_count == 0
    assert np.all(np.isfinite(res.fitness))


def test_an_assigned_twist_discards_the_history(device):
    def make():
        stop = dict(limit_lower=-0.01, limit_upper=0.01, limit_ke=0.01, limit_kd=5e-5)
        return pair(device, water=Water(), drive_ke=0.02, **stop)

    def fresh_step(q, qd):
        world = make()
        world.state.body_q.assign(q)
        world.state.body_qd.assign(qd)
        world.step(DT)
        return world.state.body_q.numpy(), world.state.body_qd.numpy()

    # a consistent twist: both hinge points move at (0.05, 0.1, 0) m/s, the child turning at 3 rad/s about z
    qd0 = np.array([[0, 0, 0, 0.05, 0.1, 0], [0, 0, 3.0, 0.05, 0.1 - 3.0 * 0.02, 0]], dtype=np.float32)
    world = make()
    world.state.body_qd.assign(qd0)
    for _ in range(4):
        world.step(DT)
    assert world.hinge_angles()[0, 0] > 0.01  # in the stop: its damping reads the twist too

    # a twist assigned from outside: the history is stale and must not be used. The same float32 operations in the
    # same order on one CPU thread: equal to the bit
    q = world.state.body_q.numpy()
    world.state.body_qd.assign(-qd0)
    world.step(DT)
    expected = fresh_step(q, -qd0)
    np.testing.assert_array_equal(world.state.body_q.numpy(), expected[0])
    np.testing.assert_array_equal(world.state.body_qd.numpy(), expected[1])

    # control: untouched, the step extrapolates from its history, so a fresh world from the same state differs (by
    # 6e-3 in the twist, measured: this comparison is not blind)
    q, qd = world.state.body_q.numpy(), world.state.body_qd.numpy()
    world.step(DT)
    assert np.abs(world.state.body_qd.numpy() - fresh_step(q, qd)[1]).max() > 1e-4

    # reset_history forgets it
    q, qd = world.state.body_q.numpy(), world.state.body_qd.numpy()
    world.reset_history()
    world.step(DT)
    expected = fresh_step(q, qd)
    np.testing.assert_array_equal(world.state.body_q.numpy(), expected[0])
    np.testing.assert_array_equal(world.state.body_qd.numpy(), expected[1])


def test_evaluating_the_forces_twice_between_steps_changes_nothing(device):
    # a diagnostic eval_forces between steps must not consume the twist history (it once did: 5e-3 in the twist)
    world = pair(device, water=Water(), drive_ke=0.02)
    world.control.hinge_target.assign(np.array([0.3], dtype=np.float32))
    for _ in range(3):
        world.step(DT)
    world.eval_forces(world.state)
    first = world.physics.body_qd_force.numpy().copy()
    world.eval_forces(world.state)
    np.testing.assert_array_equal(world.physics.body_qd_force.numpy(), first)
    assert np.abs(first - world.state.body_qd.numpy()).max() > 1e-6  # the history is in use: not the plain twist


def test_the_step_study_counts_random_networks_that_fail_and_refuses_bad_options(capsys):
    from warp_animats.experiments.timestep import main

    args = ["--dts", "0.01", "0.0025", "--seconds", "0.2", "--random-networks", "3", "--genome-scale", "3"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "3 random networks (weights N(0, 3), seed 0), closed loop" in out
    rows = [line.split() for line in out.splitlines() if line.split()[:1] == ["0.01"]]
    assert len(rows) == 2 and rows[1][1] == "0"  # the open-loop row, then the random networks': none failed
    assert float(rows[0][6]) > 0.0  # the hinges' deviation from the run at dt / 4, degrees
    # several phases of the wave in one batch: the median and, in parentheses, the largest
    assert main(["--dts", "0.01", "0.0025", "--seconds", "0.2", "--phases", "3"]) == 0
    out = capsys.readouterr().out
    assert "median (largest) over 3 phases" in out
    row = next(line for line in out.splitlines() if line.split()[:1] == ["0.01"])
    med, big = (float(v.strip("()")) for v in row.split()[4:6])  # percent of D(0)
    assert 0.0 < med <= big
    # the criterion's verdict per step, on the largest deviation over the phases
    verdict = next(line for line in out.splitlines() if line.startswith("criterion,"))
    word, worst = re.search(r"dt 0\.01: (holds|fails) \(([0-9.]+) %\)", verdict).groups()
    assert abs(float(worst) - big) <= 1e-3 and word == ("holds" if big <= 1.0 else "fails")
    for bad, field in ((["--random-networks", "-1"], "--random-networks"), (["--genome-scale", "0"], "--genome-scale"),
                       (["--drag-integration", "semi"], "--drag-integration"), (["--phases", "0"], "--phases")):
        with pytest.raises(SystemExit) as err:
            main(["--dts", "0.01", *bad])
        assert err.value.code == 2 and field in capsys.readouterr().err


def test_the_step_study_moves_every_hinges_limits_and_refuses_it_for_a_driven_scene(capsys):
    from warp_animats.experiments.timestep import main

    def fitness(*extra):
        assert main(["--dts", "0.01", "--seconds", "0.3", "--amplitude", "0.5", "--frequency", "12.5", *extra]) == 0
        out = capsys.readouterr().out
        return out, float(next(line for line in out.splitlines() if line.split()[:1] == ["0.01"]).split()[2])

    _, scene = fitness()
    out, narrow = fitness("--limits-deg", "-5", "5")
    assert "every hinge's limits -5 to 5 deg" in out
    # hinges held within +-5 degrees barely beat: the fish's summed distance changes (the scene's limits are +-60)
    assert abs(narrow - scene) > 1e-3 * scene
    for bad in (["--limits-deg", "10", "-10"], ["--limits-deg", "-200", "30"]):
        with pytest.raises(SystemExit) as err:
            main(["--dts", "0.01", *bad])
        assert err.value.code == 2 and "--limits-deg" in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:
        main(["--scene", "plate_fish_direct", "--dts", "0.01", "--limits-deg", "-90", "90"])
    assert err.value.code == 2 and "drives its hinges" in capsys.readouterr().err
