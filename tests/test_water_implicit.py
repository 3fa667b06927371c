"""Implicit drag (``[water] drag_integration = "implicit"``, ``kernels/water_implicit.py``): the drag Jacobian
against finite differences and closed forms, the step's exactness for a plate's quadratic decay at any step, the
projection with the drag-augmented masses, and a fish at 10 ms against a fine explicit run."""

import dataclasses
import sys

import numpy as np
import pytest
import scipy.spatial.transform as sst

from warp_animats import mesh, physics

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib
from warp_animats.rollout import Evaluator
from warp_animats.scene import SceneError, load_scene, parse_scene, scene_path
from warp_animats.water import Water, water_wrench
from warp_animats.world import World

RHO = 1000.0
PLATE_SIZE = (0.04, 0.005, 0.03)  # the fish's plate, normal along y
PLATE = mesh.box(PLATE_SIZE, segments=1)
QUAT = np.array([0.1, 0.2, 0.3, 0.9]) / np.linalg.norm([0.1, 0.2, 0.3, 0.9])


def body_frame_wrench(xi, **kw):
    """The water wrench (torque, force) in the body frame for a body-frame twist (omega, v), float64 [6]."""
    rot = sst.Rotation.from_quat(QUAT).as_matrix()
    force, torque = water_wrench(
        PLATE, linear_velocity=rot @ xi[3:], angular_velocity=rot @ xi[:3], orientation=QUAT, **kw
    )
    return np.r_[rot.T @ torque, rot.T @ force]


@pytest.mark.parametrize("rule", ["exact", "centroid"])
@pytest.mark.parametrize("surface", [None, 0.004])
def test_the_drag_jacobian_is_the_derivative_of_the_drag_wrench(rng, rule, surface):
    kw = dict(drag_rule=rule, linear_drag=0.7, surface_height=surface, buoyancy=False)
    for _ in range(3):
        xi = np.r_[rng.normal(0.0, 5.0, 3), rng.normal(0.0, 0.3, 3)]
        rot = sst.Rotation.from_quat(QUAT).as_matrix()
        *_, jac = water_wrench(
            PLATE, linear_velocity=rot @ xi[3:], angular_velocity=rot @ xi[:3], orientation=QUAT, jacobian=True, **kw
        )
        numeric = np.zeros((6, 6))
        h = 1e-3
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            numeric[:, k] = (body_frame_wrench(xi + e, **kw) - body_frame_wrench(xi - e, **kw)) / (2 * h)
        # float32 wrenches differenced over h = 1e-3: measured 1e-5 of the largest entry; a wrong block is O(1)
        assert np.abs(jac - numeric).max() < 2e-4 * np.abs(numeric).max()
        assert np.array_equal(jac, jac.T)
        assert np.linalg.eigvalsh(jac).max() <= 1e-6 * np.abs(jac).max()  # the drag never adds energy


def test_a_translating_plate_has_the_closed_form_jacobian():
    u = 0.3
    *_, jac = water_wrench(PLATE, linear_velocity=(0.0, u, 0.0), angular_velocity=(0.0, 0.0, 0.0), jacobian=True)
    lx, _, lz = PLATE_SIZE
    # only the leading +y face drags: F = -k u^2, and int (r x n)(r x n)^T dA = a diag(lz^2, 0, lx^2) / 12
    k = 0.5 * RHO * lx * lz
    expected = np.zeros((6, 6))
    expected[4, 4] = -2.0 * k * u
    expected[0, 0] = -2.0 * k * u * lz**2 / 12.0
    expected[2, 2] = -2.0 * k * u * lx**2 / 12.0
    assert np.allclose(jac, expected, rtol=1e-5, atol=1e-9 * abs(expected[4, 4]))  # float32 sums of exact terms


def free_plate(device, integration, density=RHO):
    water = Water(density=RHO, drag_rule="exact", buoyancy=False, drag_integration=integration)
    world = World([physics.BodyDef("p", PLATE, density)], [], water=water, device=device)
    world.model.gravity = (0.0, 0.0, 0.0)
    return world


@pytest.mark.parametrize("axis", ["normal", "spin"])
def test_a_plates_quadratic_decay_is_exact_at_any_step(device, axis):
    """Under ``F = -c |v| v`` alone, ``1 / v`` grows by ``c dt / m`` a step: the linearly implicit midpoint step
    ``dv = -dt c v^2 / (m + dt c v)`` does that exactly; the explicit step at this size reverses and diverges."""
    density, dt, steps = 100.0, 0.02, 10  # a light plate (0.6 g) at 20 ms: c v dt / m = 20 at the start
    twist = np.zeros(6, dtype=np.float32)
    index = 4 if axis == "normal" else 2
    twist[index] = 1.0 if axis == "normal" else 20.0
    ends = {}
    for integration in ("implicit", "explicit"):
        world = free_plate(device, integration, density)
        world.state.body_qd.assign(twist[None, :])
        with np.errstate(all="ignore"):
            world.simulate(steps * dt, dt)
        ends[integration] = world.state.body_qd.numpy()[0].astype(np.float64)
    world = free_plate(device, "implicit", density)
    force, torque = water_wrench(
        PLATE, linear_velocity=twist[3:].astype(np.float64), angular_velocity=twist[:3].astype(np.float64)
    )
    drag = (torque[2] if axis == "spin" else force[1]) / twist[index] ** 2
    inertia = (
        world.model.body_mass.numpy()[0] if axis == "normal" else world.model.body_inertia.numpy()[0][2, 2]
    )
    exact = 1.0 / (1.0 / twist[index] - drag * steps * dt / inertia)
    assert ends["implicit"][index] == pytest.approx(exact, rel=1e-5)  # float32 over 10 steps
    others = np.delete(ends["implicit"], index)
    assert np.abs(others).max() < 1e-6 * abs(exact)
    explicit = ends["explicit"][index]
    assert not np.isfinite(explicit) or abs(explicit - exact) > abs(exact)


def test_implicit_drag_needs_the_direct_projection_and_reads_from_the_scene(device):
    water = Water(density=RHO, drag_rule="exact", drag_integration="implicit")
    bodies = [physics.BodyDef("a", PLATE, RHO), physics.BodyDef("b", PLATE, RHO, position=(-0.04, 0.0, 0.0))]
    hinge = physics.HingeDef("j", 0, 1, anchor=(-0.02, 0.0, 0.0), axis=(0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="joint_solver = 'direct'"):
        World(bodies, [hinge], water=water, device=device, solver=physics.SolverConfig(solver="gauss_seidel"))
    with pytest.raises(ValueError, match="drag_integration"):
        Water(drag_integration="semi")
    data = tomllib.loads(scene_path("plate_fish").read_text())
    for value, ok in (("implicit", True), ("explicit", True), ("semi", False)):
        data["water"]["drag_integration"] = value
        if ok:
            assert parse_scene(data).water.drag_integration == value
        else:
            with pytest.raises(SceneError, match="drag_integration"):
                parse_scene(data)


def test_the_projection_closes_the_hinges_with_the_drag_augmented_masses(device):
    water = Water(density=RHO, drag_rule="exact", drag_integration="implicit")
    bodies = [physics.BodyDef("a", PLATE, 300.0), physics.BodyDef("b", PLATE, 300.0, position=(-0.04, 0.0, 0.0))]
    hinge = physics.HingeDef("j", 0, 1, anchor=(-0.02, 0.0, 0.0), axis=(0.0, 0.0, 1.0), drive_ke=0.05, servo=True,
                             limit_lower=-1.0, limit_upper=1.0)
    world = World(bodies, [hinge], water=water, device=device, solver=physics.SolverConfig(solver="direct"))
    dt = 0.01
    for i in range(50):  # a light tail slammed to and fro at 5 Hz, 10-ms steps
        world.control.hinge_target.assign(np.array([0.9 if (i // 10) % 2 == 0 else -0.9], np.float32))
        world.step(dt)
    q = world.state.body_q.numpy().astype(np.float64)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(world.state.body_qd.numpy()))
    rot = [sst.Rotation.from_quat(q[b, 3:]) for b in range(2)]
    gap = (q[0, :3] + rot[0].apply((-0.02, 0.0, 0.0))) - (q[1, :3] + rot[1].apply((0.02, 0.0, 0.0)))
    assert np.linalg.norm(gap) < 1e-6  # the direct solve's float32 closure (1e-8 m measured without drag)
    assert abs(world.hinge_angles()[0, 0]) <= 1.0 + 1e-4


def test_the_fish_at_10_ms_with_implicit_drag_follows_a_fine_explicit_run():
    base = load_scene("plate_fish")
    curves = {}
    for dt, integration in ((0.01, "implicit"), (0.000625, "explicit")):
        sim = dataclasses.replace(base.simulation, dt=dt, substeps=round(0.02 / dt), episode_seconds=2.0,
                                  joint_solver="direct")
        water = dataclasses.replace(base.water, drag_integration=integration)
        ev = Evaluator(dataclasses.replace(base, simulation=sim, water=water), capacity=1, device="cpu")
        res = ev.evaluate_open_loop(
            lambda t: np.array([[0.5 + 0.3 * np.sin(2 * np.pi * 1.5 * t - k) for k in range(3)]]), record=[0]
        )
        curves[integration] = res.recording.distance[:, 0]
    # the step study's criterion (D(t) within 1 % of D(0)); measured over 10 s: 0.18 % of D(0) against dt / 4
    dev = np.max(np.abs(curves["implicit"] - curves["explicit"])) / curves["explicit"][0]
    assert dev < 0.005
