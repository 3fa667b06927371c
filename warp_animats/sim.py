"""The one place that calls ``warp.sim``: building the articulated model, its states, and the integrator.

A later move to warp.sim's successor (Newton) touches this module only. Everything else sees plain Warp arrays:
``state.body_q`` (transforms of the body origins, world), ``state.body_qd`` and ``state.body_f`` with the
conventions below.

Integrator: XPBD (``warp.sim.XPBDIntegrator``), chosen by measurement on the six-plate fish (2-core CPU, see the
water issue's note and ``scripts/bench_water.py``):

* stability: XPBD's joints are position constraints, stable at the fish's step (1/600 s and above) with no
  gain tuning; the semi-implicit integrator's penalty joints blew up at 1/600 s with default attachment gains.
* joint error: with 4 iterations the hinge-point separation stays below 1e-4 m under swimming loads.
* speed: ~3-4x the semi-implicit integrator and ~6x Featherstone for a bare fish at N = 1024.
* conventions: maximal coordinates, so every body's velocity is directly available to the water kernel; Featherstone
  would need child-link twists rebuilt from ``joint_qd`` and wrenches about the world origin.

Conventions (XPBD and semi-implicit, ``warp/sim/integrator.py::integrate_rigid_body``), pinned by
``tests/test_sim.py``:

* ``body_q[b]``: transform (position of the body origin, rotation xyzw), world frame.
* ``body_qd[b]``: (angular velocity, linear velocity of the centre of mass), world frame, rad/s and m/s.
* ``body_f[b]``: (torque about the centre of mass, force), world frame, N m and N. Cleared by us before each step.

Angular damping is zero: the water does the damping. Gravity acts on every body through the integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

wp.config.quiet = True  # no banner when the runtime initialises


def _import_warp_sim():
    """Imports ``warp.sim`` without its deprecation notice: the pin ``<1.10`` and this module are the plan for it."""
    import warp.utils

    notice = (
        "The `warp.sim` module is deprecated and will be removed in v1.10. "
        "Please transition to using the forthcoming Newton library instead."
    )
    warp.utils.warnings_seen.add((DeprecationWarning, notice))  # warp.utils.warn skips messages already seen
    import warp.sim

    return warp.sim


_import_warp_sim()

from . import mesh as meshlib  # noqa: E402

#: World up axis (z-up, as MuJoCo and USD's ``upAxis = "Z"``).
UP = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class BodyDef:
    """A rigid body of uniform density with a closed triangle mesh in body coordinates.

    Attributes:
        name: Unique name.
        mesh: Closed triangle mesh (``trimesh.Trimesh``), body frame, m.
        density: kg/m^3.
        position: World position of the body origin at rest, m.
        rotation: World rotation at rest, quaternion (x, y, z, w).
    """

    name: str
    mesh: object
    density: float
    position: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class HingeDef:
    """A one-degree-of-freedom hinge between two bodies.

    Attributes:
        name: Unique name.
        parent: Index of the parent body.
        child: Index of the child body.
        anchor: World position of the hinge at rest, m.
        axis: World direction of the hinge axis at rest (normalised here).
        limit_lower: Lower angle limit, rad.
        limit_upper: Upper angle limit, rad.
        drive_ke: Stiffness of the joint target drive (0: no drive). XPBD uses ``1 / drive_ke`` as the
            constraint compliance.
        drive_kd: Damping of the joint target drive.
    """

    name: str
    parent: int
    child: int
    anchor: tuple
    axis: tuple
    limit_lower: float = -math.pi
    limit_upper: float = math.pi
    drive_ke: float = 0.0
    drive_kd: float = 0.0


@dataclass(frozen=True)
class IntegratorConfig:
    """Options of the XPBD integrator.

    Attributes:
        iterations: Constraint iterations per step.
        joint_relaxation: Relaxation of the joint corrections, in (0, 1]. warp.sim takes a linear and an angular
            relaxation, but it scales the linear and the angular part of the *same* positional correction by them:
            unequal values (its defaults are 0.7 and 0.4) apply a torque that no force explains, which held a
            muscle-loaded hinge 0.12 rad away from its static balance. One value is used for both.
    """

    iterations: int = 4
    joint_relaxation: float = 0.8

    def __post_init__(self):
        if not isinstance(self.iterations, int) or self.iterations < 1:
            raise ValueError(f"IntegratorConfig.iterations must be a positive integer, got {self.iterations!r}")
        if not 0.0 < self.joint_relaxation <= 1.0:
            raise ValueError(f"IntegratorConfig.joint_relaxation must be in (0, 1], got {self.joint_relaxation!r}")


@dataclass
class PhysicsModel:
    """A finalized articulated model of ``copies`` identical animats and its integrator.

    Attributes:
        model: The ``warp.sim.Model`` (bodies of copy ``c`` are ``c * bodies_per_copy + b``).
        copies: Number of replicated animats.
        bodies_per_copy: Bodies of one animat.
        hinges_per_copy: Hinges of one animat (the free root joint is not counted).
        body_mass: Mass per body of one copy, shape [bodies_per_copy], kg.
        body_volume: Volume per body of one copy, shape [bodies_per_copy], m^3.
        body_com: Centre of mass per body of one copy (body frame), shape [bodies_per_copy, 3], m.
        hinge_parent: Parent body per hinge (global index), int32 [copies * hinges_per_copy].
        hinge_child: Child body per hinge (global index), int32 [copies * hinges_per_copy].
        hinge_X_p: Hinge frame in the parent body, transform [copies * hinges_per_copy].
        hinge_X_c: Hinge frame in the child body, transform [copies * hinges_per_copy].
        hinge_axis: Hinge axis in the hinge frame, vec3 [copies * hinges_per_copy].
        hinge_limit_lower: rad, float [copies * hinges_per_copy] (host copy, numpy).
        hinge_limit_upper: rad, float [copies * hinges_per_copy] (host copy, numpy).
    """

    model: object
    integrator: object
    copies: int
    bodies_per_copy: int
    hinges_per_copy: int
    body_mass: np.ndarray
    body_volume: np.ndarray
    body_com: np.ndarray
    hinge_parent: wp.array
    hinge_child: wp.array
    hinge_X_p: wp.array
    hinge_X_c: wp.array
    hinge_axis: wp.array
    hinge_limit_lower: np.ndarray
    hinge_limit_upper: np.ndarray
    hinge_axis_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def device(self):
        """The Warp device the model lives on."""
        return self.model.device

    @property
    def body_count(self) -> int:
        """Bodies of all copies."""
        return self.model.body_count

    def state(self):
        """A new state at the rest pose (``body_q``, ``body_qd``, ``body_f``)."""
        return self.model.state()

    def control(self):
        """A new control; ``control.joint_act`` holds joint drive targets (rad) at ``hinge_axis_index``."""
        return self.model.control()

    def step(self, state_in, state_out, control, dt: float) -> None:
        """Advances ``state_in`` by ``dt`` seconds into ``state_out`` with the forces in ``state_in.body_f``."""
        self.integrator.simulate(self.model, state_in, state_out, dt, control)


def _one_copy_builder(bodies: list[BodyDef], hinges: list[HingeDef]):
    builder = wp.sim.ModelBuilder(up_vector=UP, gravity=-9.81)
    mass, volume, com = [], [], []
    for i, body in enumerate(bodies):
        props = meshlib.mass_properties(body.mesh, body.density, name=f"body '{body.name}'")
        mass.append(props.mass)
        volume.append(props.volume)
        com.append(props.com)
        q = wp.quat(*[float(x) for x in body.rotation])
        b = builder.add_body(
            origin=wp.transform(wp.vec3(*[float(x) for x in body.position]), wp.normalize(q)),
            com=wp.vec3(*props.com),
            I_m=wp.mat33(*props.inertia.flatten()),
            m=props.mass,
            name=body.name,
        )
        assert b == i
    builder.add_joint_free(child=0, name="root")
    # the free joint must start at the root's rest pose, or eval_fk would move it to the origin
    root = builder.body_q[0]
    builder.joint_q[0:7] = [*root.p, *root.q]
    axis_index = []
    for h in hinges:
        xp = _hinge_frame(bodies[h.parent], h.anchor)
        xc = _hinge_frame(bodies[h.child], h.anchor)
        axis = np.asarray(h.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)  # hinge frames are world-aligned at rest: the axis stays in world terms
        mode = wp.sim.JOINT_MODE_TARGET_POSITION if h.drive_ke > 0.0 else wp.sim.JOINT_MODE_FORCE
        axis_index.append(builder.joint_axis_total_count)
        builder.add_joint_revolute(
            parent=h.parent,
            child=h.child,
            parent_xform=xp,
            child_xform=xc,
            axis=wp.vec3(*axis),
            target=0.0 if h.drive_ke > 0.0 else None,
            target_ke=h.drive_ke,
            target_kd=h.drive_kd,
            mode=mode,
            limit_lower=h.limit_lower,
            limit_upper=h.limit_upper,
            armature=0.0,  # the default 1e-2 kg m^2 dwarfs a plate's inertia (~1e-5)
            name=h.name,
        )
    return builder, np.array(mass), np.array(volume), np.array(com), np.array(axis_index, dtype=np.int64)


def _hinge_frame(body: BodyDef, anchor) -> wp.transform:
    """Hinge frame in a body's frame: at the anchor, rotated so that it is aligned with the parent's rest frame.

    Both bodies get frames whose world orientation at rest equals the parent's, so the hinge angle is 0 at rest.
    """
    q = wp.normalize(wp.quat(*[float(x) for x in body.rotation]))
    p_local = wp.quat_rotate_inv(q, wp.vec3(*[float(x) for x in anchor]) - wp.vec3(*[float(x) for x in body.position]))
    return wp.transform(p_local, wp.quat_inverse(q))


def _replicate(one, copies: int):
    """Tiles a one-copy builder ``copies`` times (add_builder costs ~7 ms a copy; this is a few list operations)."""
    if copies == 1:
        return one
    big = wp.sim.ModelBuilder(up_vector=one.up_vector, gravity=one.gravity)
    nb, nj = one.body_count, one.joint_count
    tiled = [
        "body_inertia", "body_mass", "body_inv_inertia", "body_inv_mass", "body_com", "body_q", "body_qd",
        "body_name", "joint_type", "joint_enabled", "joint_X_p", "joint_X_c", "joint_q", "joint_qd",
        "joint_armature", "joint_axis", "joint_axis_dim", "joint_axis_mode", "joint_name", "joint_act",
        "joint_limit_lower", "joint_limit_upper", "joint_limit_ke", "joint_limit_kd", "joint_target_ke",
        "joint_target_kd", "joint_linear_compliance", "joint_angular_compliance",
    ]  # fmt: skip
    for attr in tiled:
        setattr(big, attr, list(getattr(one, attr)) * copies)

    def offset(values, step, keep_negative=False):
        v = np.asarray(values, dtype=np.int64)
        out = v[None, :] + step * np.arange(copies)[:, None]
        if keep_negative:
            out = np.where(v[None, :] < 0, v[None, :], out)
        return out.ravel().tolist()

    big.joint_parent = offset(one.joint_parent, nb, keep_negative=True)
    big.joint_child = offset(one.joint_child, nb)
    big.articulation_start = offset(one.articulation_start, nj)
    big.joint_q_start = offset(one.joint_q_start, one.joint_coord_count)
    big.joint_qd_start = offset(one.joint_qd_start, one.joint_dof_count)
    big.joint_axis_start = offset(one.joint_axis_start, one.joint_axis_total_count)
    big.joint_dof_count = one.joint_dof_count * copies
    big.joint_coord_count = one.joint_coord_count * copies
    big.joint_axis_total_count = one.joint_axis_total_count * copies
    big.body_shapes = {b: [] for b in range(nb * copies)}
    big.num_envs = copies
    return big


def build(
    bodies: list[BodyDef],
    hinges: list[HingeDef],
    *,
    copies: int = 1,
    device=None,
    integrator: IntegratorConfig | None = None,
) -> PhysicsModel:
    """Builds ``copies`` identical articulated animats in one model (body 0 is each copy's free root).

    Copies are placed on top of each other: nothing collides, so they never interact.

    Args:
        bodies: The bodies of one animat.
        hinges: Its hinges; each hinge's child must be a body that no other hinge has as child.
        copies: Number of replicated animats (>= 1).
        device: Warp device (default: Warp's default device).
        integrator: XPBD options.
    """
    if not isinstance(copies, (int, np.integer)) or copies < 1:
        raise ValueError(f"copies must be a positive integer, got {copies!r}")
    if not bodies:
        raise ValueError("bodies must hold at least one body")
    children = [h.child for h in hinges]
    if len(set(children)) != len(children) or 0 in children:
        raise ValueError("hinges: every body but the root (body 0) may be the child of at most one hinge")
    cfg = integrator or IntegratorConfig()
    one, mass, volume, com, axis_index = _one_copy_builder(bodies, hinges)
    big = _replicate(one, int(copies))
    big._ground_created = True  # no ground plane: its shape has body -1, which kernels over shapes must not write
    device = wp.get_device(device)
    model = big.finalize(device=device)
    model.ground = False

    nh = len(hinges)
    nb = len(bodies)
    idx = np.arange(copies)[:, None]
    h_parent = (np.array([h.parent for h in hinges], dtype=np.int32)[None, :] + nb * idx).ravel()
    h_child = (np.array([h.child for h in hinges], dtype=np.int32)[None, :] + nb * idx).ravel()
    xp = [one.joint_X_p[1 + j] for j in range(nh)] * copies
    xc = [one.joint_X_c[1 + j] for j in range(nh)] * copies
    ax = [one.joint_axis[one.joint_axis_start[1 + j]] for j in range(nh)] * copies
    lower = np.tile([h.limit_lower for h in hinges], copies).astype(np.float64)
    upper = np.tile([h.limit_upper for h in hinges], copies).astype(np.float64)
    axis_all = (axis_index[None, :] + one.joint_axis_total_count * idx).ravel()

    xpbd = wp.sim.XPBDIntegrator(
        iterations=cfg.iterations,
        joint_linear_relaxation=cfg.joint_relaxation,
        joint_angular_relaxation=cfg.joint_relaxation,
        angular_damping=0.0,
    )
    return PhysicsModel(
        model=model,
        integrator=xpbd,
        copies=int(copies),
        bodies_per_copy=nb,
        hinges_per_copy=nh,
        body_mass=mass,
        body_volume=volume,
        body_com=com,
        hinge_parent=wp.array(h_parent, dtype=wp.int32, device=device),
        hinge_child=wp.array(h_child, dtype=wp.int32, device=device),
        hinge_X_p=wp.array(xp, dtype=wp.transform, device=device),
        hinge_X_c=wp.array(xc, dtype=wp.transform, device=device),
        hinge_axis=wp.array(ax, dtype=wp.vec3, device=device),
        hinge_limit_lower=lower,
        hinge_limit_upper=upper,
        hinge_axis_index=axis_all,
    )
