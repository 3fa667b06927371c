"""The direct hinge solve (``SolverConfig(solver="direct")``, ``kernels/articulation_direct.py``): it closes every
hinge of an animat in one projection, agrees with a converged Gauss-Seidel projection, holds hard limits, drives a
servo as the Gauss-Seidel servo does, conserves a free chain's momentum, and a scene names it or is refused."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import warp as wp
from warp_animats.kernels import direct_rows

from tests.synthetic_rollout import quat_mul
from tests.test_physics_step import _world_trajectory
from tests.test_scene import _expect, fish_data  # noqa: F401 (a fixture)
from tests.test_timestep import pair, qmul
from tests.water_reference import rotate
from warp_animats import physics
from warp_animats.animat import Animat, scene_definitions
from warp_animats.run import scene_with_episode
from warp_animats.scene import load_scene
from warp_animats.transforms import quat_rotate
from warp_animats.water import Water
from warp_animats.world import World

DIRECT = physics.SolverConfig(solver="direct")


def _use(world, config):
    """``world`` stepped by a solver of ``config`` from now on (the world's own is the scene's or the default)."""
    world.physics.solver = physics.Solver(world.model, config)
    return world


def _without_water(config, device, scene="plate_fish"):
    """A scene's bodies and hinges in empty space (no water, no gravity): the plate fish's 6 and 5 (a chain), the
    frog's 9 and 8 (a tree: a body and two legs of 4)."""
    bodies, hinges, _, _ = scene_definitions(load_scene(scene))
    world = World(bodies, hinges, device=device, solver=config)
    world.model.gravity = (0.0, 0.0, 0.0)
    return world


def _kick(world, seed=7, spin=6.0, speed=0.3):
    """Random twists on every body (rad/s, m/s): the free step then pulls the hinges apart."""
    rng = np.random.default_rng(seed)
    qd = np.concatenate(
        [
            rng.uniform(-spin, spin, (world.model.body_count, 3)),
            rng.uniform(-speed, speed, (world.model.body_count, 3)),
        ],
        axis=1,
    )
    world.state.body_qd.assign(qd.astype(np.float32))


def _residuals(world):
    """The largest hinge-point gap (m) and axis misalignment (|a_p x a_c|) over the model's hinges."""
    m = world.model
    q = world.state.body_q.numpy().astype(np.float64)
    p, c = q[m.hinge_parent.numpy()], q[m.hinge_child.numpy()]
    xp, xc = m.hinge_X_p.numpy().astype(np.float64), m.hinge_X_c.numpy().astype(np.float64)
    axis = m.hinge_axis.numpy().astype(np.float64)
    d = p[:, :3] + quat_rotate(p[:, 3:], xp[:, :3]) - c[:, :3] - quat_rotate(c[:, 3:], xc[:, :3])
    gap = np.linalg.norm(d, axis=1)
    ap = quat_rotate(quat_mul(p[:, 3:], xp[:, 3:]), axis)
    ac = quat_rotate(quat_mul(c[:, 3:], xc[:, 3:]), axis)
    return float(gap.max()), float(np.linalg.norm(np.cross(ap, ac), axis=1).max())


@pytest.mark.parametrize("scene", ["plate_fish", "frog"])
def test_one_direct_projection_closes_every_hinge_where_two_gauss_seidel_passes_do_not(scene, device):
    dt = 0.005
    out = {}
    for name, config in (("gs2", physics.SolverConfig(iterations=2)), ("direct", DIRECT)):
        world = _without_water(config, device, scene)
        _kick(world)
        world.step(dt)
        out[name] = _residuals(world)
    # two passes leave a visible gap (measured: fish 5.2e-4 m and 2.1e-2 of axis misalignment, frog 1.3e-3 m and
    # 7.1e-2) ...
    assert out["gs2"][0] > 1e-5
    # ... the direct solve closes them to float32 rounding of poses ~0.1 m from the origin (ulp 7e-9 m; measured:
    # fish 1.0e-8 m and 6.5e-8, frog 1.6e-8 m and 1.8e-8): chord-Newton iterations, each shrinking the residual
    # ~10-100-fold, until it is below 1e-7 relative to 1 + |P| (SolverConfig.newton_tolerance)
    assert out["direct"][0] < 1e-7
    assert out["direct"][1] < 1e-6


def _gentle_wave(n_outputs):
    """The step study's wave (a 0.3, 1.5 Hz): the fish's hinges stay clear of their hard limits."""
    return lambda t: np.array([[0.5 + 0.3 * np.sin(2.0 * np.pi * 1.5 * t - k) for k in range(n_outputs)]])


def test_a_fish_rollout_agrees_with_a_converged_gauss_seidel_projection(device):
    scene = scene_with_episode(load_scene("plate_fish"), 0.3)
    # the projections compared with the drag explicit (Gauss-Seidel cannot take the implicit drag's 6x6 masses)
    scene = dataclasses.replace(scene, water=dataclasses.replace(scene.water, drag_integration="explicit"))
    runs = {}
    for name, solver, passes in (("gs64", "gauss_seidel", 64), ("direct", "direct", 2)):
        sim = dataclasses.replace(scene.simulation, dt=0.0025, substeps=8, joint_iterations=passes, joint_solver=solver)
        runs[name] = _world_trajectory(
            dataclasses.replace(scene, simulation=sim), 1, _gentle_wave(scene.n_outputs), False
        )
    diff = np.abs(runs["direct"] - runs["gs64"])[..., :3].max()
    swim = np.abs(runs["gs64"][-1, :, :3] - runs["gs64"][0, :, :3]).max()
    # the two converge to the same hinges, with impulse directions differing only at the step's rotation (the
    # axis rows: normal to the start's axis here, to the current one there): measured 8e-7 m after 0.3 s (120
    # steps; 64 against 128 passes: 4e-7, 16 passes: 1.1e-5) against a swim of ~2 cm. Where a hinge hits a hard
    # limit the two part (9e-5 m with a stronger wave): the direct solve holds the limit with a multiplier that is
    # zero once the hinge leaves it, Gauss-Seidel's summed pushes may leave it pushing a hinge already inside
    assert swim > 1e-3
    assert diff < 1e-5, diff


def test_a_joint_pushed_into_its_hard_limit_stays_within_it(device):
    from tests.test_sim import _two_plate_chain

    bodies, hinges = _two_plate_chain()  # limits +-1 rad
    world = World(bodies, hinges, device=device, solver=DIRECT)
    world.model.gravity = (0.0, 0.0, 0.0)
    qd = world.state.body_qd.numpy()
    qd[1] = [0, 0, 20.0, 0, -20.0 * 0.025, 0]  # the child spun hard about the hinge: it hits 1 rad in 50 ms
    world.state.body_qd.assign(qd)
    worst_angle, worst_gap = 0.0, 0.0
    for _ in range(300):
        world.step(1.0 / 600.0)
        worst_angle = max(worst_angle, abs(world.hinge_angles()[0, 0]))
        worst_gap = max(worst_gap, _residuals(world)[0])
    # the limit row is solved with the others (measured: the angle stays at 1 rad to float32 rounding of an angle
    # read through quaternions, ~1e-7; the Gauss-Seidel projection's test allows 0.05 rad), and the impact leaves
    # the hinge closed (measured 1.2e-7 m; the Gauss-Seidel test allows 1 mm)
    assert worst_angle > 0.99  # it did reach the limit
    assert worst_angle < 1.0 + 1e-5
    assert worst_gap < 1e-6


def test_the_warm_start_moves_only_rounding_and_lives_in_the_state(device):
    """Each step's solve starts from the last step's multipliers (``State.hinge_multiplier``): fish stepped so swim
    as fish whose multipliers are zeroed before every step, to rounding; the state carries them, ``assign`` copies
    them, ``clear_history`` forgets them, and an end stop's hinge is flagged (no warm start after it)."""
    scene = load_scene("plate_fish")
    dt = scene.simulation.dt
    final, worlds = {}, {}
    for mode in ("warm", "cold"):
        w = Animat(scene, copies=3, device=device).world
        for k in range(400):
            if k % 4 == 0:  # three waves of 2, 5 and 9 Hz
                phase = 2.0 * math.pi * np.array([[2.0], [5.0], [9.0]]) * k * dt + np.arange(3)
                w.set_commands((0.5 + 0.4 * np.sin(phase)).astype(np.float32))
            if mode == "cold":
                w.state.hinge_multiplier.zero_()
            w.step(dt)
        final[mode], worlds[mode] = w.state.body_q.numpy(), w
    # each solve stops at float32 rounding (newton_tolerance 1e-7) from either start; over 2 s the swims carry that
    # apart by 4.3e-6 (measured; positions up to 0.76 m), where a wrong first guess that still converged would not
    # show and one that did not would move the fish by millimetres
    assert np.abs(final["warm"] - final["cold"]).max() < 1e-4
    state = worlds["warm"].state
    lam = state.hinge_multiplier.numpy()
    assert np.isfinite(lam).all() and np.abs(lam[:, :2]).max() > 0.0 and np.isin(lam[:, 5], (0.0, 1.0)).all()
    other = worlds["cold"].state
    other.assign(state)
    assert np.array_equal(other.hinge_multiplier.numpy(), lam)
    state.clear_history()
    assert not state.hinge_multiplier.numpy().any()

    from tests.test_sim import _two_plate_chain

    bodies, hinges = _two_plate_chain()  # limits +-1 rad
    world = World(bodies, hinges, device=device, solver=DIRECT)
    world.model.gravity = (0.0, 0.0, 0.0)
    qd = world.state.body_qd.numpy()
    qd[1] = [0, 0, 20.0, 0, -20.0 * 0.025, 0]  # into the limit within 50 ms
    world.state.body_qd.assign(qd)
    flags = []
    for _ in range(60):
        world.step(1.0 / 600.0)
        flags.append(world.state.hinge_multiplier.numpy()[0, 5])
    assert flags[0] == 0.0 and max(flags) == 1.0


def _servo_angles(config, device, seconds=0.3, dt=1.0 / 600.0):
    """The hinge angle each step of a stiff servo pair in water following a 4-Hz, 0.3-rad target."""
    world = _use(pair(device, water=Water(), drive_ke=0.05, drive_kd=0.0, servo=True), config)
    angles = []
    for n in range(round(seconds / dt)):
        world.control.hinge_target.assign([0.3 * math.sin(2.0 * math.pi * 4.0 * n * dt)])
        world.step(dt)
        angles.append(world.hinge_angles()[0, 0])
    return np.array(angles)


def test_a_servo_hinge_follows_its_target_as_the_gauss_seidel_servo_does(device):
    gs = _servo_angles(physics.SolverConfig(iterations=64), device)
    direct = _servo_angles(DIRECT, device)
    # it follows the target's 0.3-rad swing (measured: up to 0.3015 rad, the stiff servo near its target)
    assert direct.max() > 0.2
    # the same compliant constraint, solved jointly with the hinge rows rather than in turn: measured 1e-6 rad apart
    # over 180 steps (64 against 2 passes: 1.3e-5); 1e-5 rad is 3e-5 of the swing
    assert np.abs(direct - gs).max() < 1e-5


def test_a_free_chain_keeps_its_linear_momentum_and_energy(device):
    world = _without_water(DIRECT, device)
    _kick(world, spin=2.0, speed=0.1)
    world.step(0.002)  # the first step makes the kick's twists consistent with the hinges

    def momentum_and_energy():
        m = world.model
        qd = world.state.body_qd.numpy().astype(np.float64)
        q = world.state.body_q.numpy().astype(np.float64)
        mass = m.copy_body_mass
        p = (mass[:, None] * qd[:, 3:]).sum(axis=0)
        energy = 0.5 * (mass * (qd[:, 3:] ** 2).sum(axis=1)).sum()
        inertia = m.body_inertia.numpy().astype(np.float64)
        for b in range(m.body_count):
            rot = np.stack([rotate(q[b, 3:], e) for e in np.eye(3)], axis=1)
            energy += 0.5 * qd[b, :3] @ rot @ inertia[b] @ rot.T @ qd[b, :3]
        return p, energy

    p0, e0 = momentum_and_energy()
    for _ in range(250):  # 0.5 s
        world.step(0.002)
    p1, e1 = momentum_and_energy()
    # every hinge-point impulse moves two bodies by equal and opposite momenta (axis and angle rows move none):
    # the total is kept to float32 rounding of twists times masses (measured: to 1.5e-7 of its scale, 2e-3
    # kg m/s, over 250 steps; 1e-5 allows rounding summed over the steps)
    scale = (world.model.copy_body_mass * np.abs(world.state.body_qd.numpy()[:, 3:]).max()).sum()
    assert np.abs(p1 - p0).max() < 1e-5 * scale
    # a position projection is not exactly energy conserving (it removes the kinetic energy of the motion normal
    # to the hinges at each step's rotation); a free chain without forces must not gain energy, nor lose much:
    # measured -1.7 % over 0.5 s
    assert e1 < e0 * (1.0 + 1e-3)
    assert e1 > e0 * 0.95


def test_the_added_mass_model_is_solved_directly_too(device):
    scene = scene_with_episode(load_scene("plate_fish_added_mass"), 0.1)
    # the projections compared with the drag explicit (Gauss-Seidel cannot take the implicit drag's 6x6 masses)
    scene = dataclasses.replace(scene, water=dataclasses.replace(scene.water, drag_integration="explicit"))
    runs = {}
    for name, solver, passes in (("gs64", "gauss_seidel", 64), ("direct", "direct", 2)):
        sim = dataclasses.replace(scene.simulation, dt=0.0025, substeps=8, joint_iterations=passes, joint_solver=solver)
        runs[name] = _world_trajectory(
            dataclasses.replace(scene, simulation=sim), 1, _gentle_wave(scene.n_outputs), False
        )
    # the 3x3 effective inverse masses in both: the same tolerance as without added mass (measured 8e-7 m after
    # 0.1 s; 64 against 128 passes: 2.6e-7)
    assert np.abs(runs["direct"] - runs["gs64"])[..., :3].max() < 1e-5


def test_a_scene_names_the_direct_solve_or_is_refused(fish_data, tmp_path):  # noqa: F811
    from warp_animats.scene import parse_scene

    fish_data["simulation"]["joint_solver"] = "direct"
    assert parse_scene(fish_data).simulation.joint_solver == "direct"
    del fish_data["simulation"]["joint_solver"]
    assert parse_scene(fish_data).simulation.joint_solver == "gauss_seidel"
    fish_data["simulation"]["joint_solver"] = "lu"
    _expect(fish_data, "[simulation]", "joint_solver", "'direct'", "'lu'", tmp_path=tmp_path)


def test_the_solver_config_refuses_an_unknown_projection():
    with pytest.raises(ValueError, match="joint_solver"):
        physics.SolverConfig(solver="jacobi")
    with pytest.raises(ValueError, match="newton_iterations"):
        physics.SolverConfig(solver="direct", newton_iterations=0)


def _driven(scene, copies, seconds, draw, seed, device):
    """``copies`` of a scene's animat stepped for ``seconds``, new commands ``draw(rng, (copies, outputs))`` every
    control step; yields the world and how far past a limit its worst hinge ended, rad, after every step."""
    sc = load_scene(scene)
    dt = sc.simulation.dt
    w = Animat(sc, copies=copies, device=device).world
    lower = w.model.hinge_lower.numpy().reshape(w.copies, -1)
    upper = w.model.hinge_upper.numpy().reshape(w.copies, -1)
    rng = np.random.default_rng(seed)
    for k in range(round(seconds / dt)):
        if k % sc.simulation.substeps == 0:
            w.set_commands(draw(rng, (w.copies, w.control.command_count)).astype(np.float32))
        w.step(dt)
        angle = w.hinge_angles()
        yield w, float(np.max(np.maximum(lower - angle, angle - upper)))


def test_the_frogs_end_stops_hold_when_several_are_hit_at_once(device):
    """Frogs driven by random commands (uniform in [0, 1], a new one every control step) hit several leg limits in
    one step (a hip at its upper limit with the knee and ankle at their lower ones); every step ends with each hinge
    within its limits, to rounding.

    Releasing every limit row whose multiplier would pull at once cycled there between two sets of active limits
    until the iterations ran out (0.4.x-0.7.0: this test's worst step ended 0.048 rad past a limit, another seed's
    0.015); the solve now releases one at a time, the one that would pull most."""
    worst = 0.0
    for _, past in _driven("frog", 48, 0.6, lambda rng, shape: rng.uniform(0.0, 1.0, shape), 3, device):
        worst = max(worst, past)
    # measured 3.6e-7 rad: the solve's tolerance (1e-7 relative to 1 + |theta|) at a 150-degree limit; 1e-5 leaves
    # room for rounding, where a cycle leaves centiradians
    assert worst < 1e-5, worst


@pytest.mark.parametrize("scene, seed", [("plate_fish", 1), ("frog", 2)])
def test_bang_bang_commands_end_every_step_with_the_hinges_closed(scene, seed, device):
    """Animats driven by bang-bang commands (each 0 or 1, a new one every control step, as evolved swims are) turn
    their lightest bodies by most of a radian in a step; every step still ends with each hinge closed and within its
    limits, to rounding.

    There the chord iterations (the step's start's Jacobian) shrink the residual by only 0.5-1x an iteration: with 8
    of them (0.7.1) 1 % of the fish's copy-steps ended with a residual above 1e-5 and some past a limit by 0.1 rad;
    the solve now goes on with Newton iterations (the Jacobian re-evaluated at the iterate) where every turn is
    below a radian."""
    gap = axes = worst = 0.0
    for w, past in _driven(scene, 64, 0.5, lambda rng, shape: rng.integers(0, 2, shape), seed, device):
        g, a = _residuals(w)
        gap, axes, worst = max(gap, g), max(axes, a), max(worst, past)
    # measured: fish 4.9e-5 m, 1e-11, 1.2e-7 rad; frog below 1e-5 (0.7.1: 2.1e-3 m and 0.028 rad, 1.7e-3 m). The
    # solve stops at 1e-7 relative where it converges; a copy whose body turns by more than a radian in the step gets
    # no Newton iterations (RELINEARIZE_MAX_TURN) and may end its 8 chord iterations 1e-5 to 1e-4 m apart
    assert gap < 2e-4 and axes < 1e-5 and worst < 1e-5, (gap, axes, worst)


@wp.kernel
def _turn_differentials(phi: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    out[i] = direct_rows.turn_differential(phi[i])


def test_the_turn_differential_is_the_rotation_updates_derivative(device):
    """``turn_differential(phi)`` is the derivative of the rotation ``turned(q0, phi)`` (world frame) in ``phi``:
    central differences of the update (float64, here) agree with it at turns up to 3 rad."""
    rng = np.random.default_rng(5)
    phis = rng.normal(0.0, 1.0, (16, 3)) * np.linspace(0.0, 3.0, 16)[:, None]
    out = wp.zeros(16, dtype=wp.mat33, device=device)
    wp.launch(_turn_differentials, dim=16, inputs=[wp.array(phis.astype(np.float32), dtype=wp.vec3, device=device)],
              outputs=[out], device=device)
    q0 = np.array([0.2, -0.4, 0.1, 0.9]) / np.linalg.norm([0.2, -0.4, 0.1, 0.9])

    def turned(phi):  # kernels/articulation.py's turned: normalize([phi / 2, 1] q0)
        q = qmul(np.array([*(0.5 * phi), 1.0]), q0)
        return q / np.linalg.norm(q)

    eps = 1e-6
    for phi, T in zip(phis, out.numpy()):
        numeric = np.zeros((3, 3))
        for k in range(3):
            d = np.eye(3)[k] * eps
            rel = qmul(turned(phi + d), np.array([*-turned(phi - d)[:3], turned(phi - d)[3]]))
            numeric[:, k] = 2.0 * rel[:3] * np.sign(rel[3]) / (2.0 * eps)  # the small turn's rotation vector
        # float32 T against float64 differences: 1e-6 of entries of order 1
        assert np.abs(T - numeric).max() < 1e-5, (phi, T, numeric)


def test_evolved_frogs_that_blew_up_a_first_newton_solve_swim_through(device):
    """Three evolved frogs (``tests/data/frog_blowup_genomes.json``) failed their evaluation (a body past 50 m/s)
    under a first 0.7.2 solve with no limit on the turns where it took Newton iterations: a foot at a 17-rad free turn
    ended at 182 rad, and 32 chord iterations drifted another to 52 rad. With RELINEARIZE_MAX_TURN each swims its
    10-s episode."""
    data = json.loads((Path(__file__).parent / "data" / "frog_blowup_genomes.json").read_text())
    genomes = np.asarray(data["genomes"], dtype=np.float32)
    from warp_animats.rollout import Evaluator

    ev = Evaluator(load_scene("frog"), capacity=len(genomes), device=device)
    res = ev.evaluate(genomes, seed=0)
    assert not res.failed.any() and np.all(np.isfinite(res.fitness)), res.fitness
