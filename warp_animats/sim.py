"""The one place that calls ``warp.sim``: building the articulated model, its states, and the time step.

A later move to warp.sim's successor (Newton) touches this module only. Everything else sees plain Warp arrays:
``state.body_q`` (transforms of the body origins, world), ``state.body_qd`` and ``state.body_f`` with the
conventions below.

Time step: the forces (water, muscles, explicit hinge springs and soft end stops) at the start of the step, with
velocity-dependent ones at the mid-step twist extrapolated to the start (:meth:`PhysicsModel.record_force_velocity`);
warp.sim's unconstrained rigid-body step (``Integrator.integrate_bodies``: forces, gravity, gyroscopic term, symplectic
Euler); then the hinges projected Gauss-Seidel style per animat (``kernels/articulation.py``, the XPBD scheme of Mueller
et al. 2020, with SHAKE's start-of-step lever arms) and the velocities updated by the projection's corrections. Second
order where nothing impacts (``scripts/timestep_study.py``, the muscle fish's distance curve against a run at a quarter
of the step: 13 %, 3.2 % and 0.80 % of the start distance at 2.5, 1.25 and 0.625 ms; the earlier first-order form: 7.1 %
and 3.5 % at 2.5 and 1.25 ms); compliant servo drives are first order (``HingeDef.servo``; a drive through ``drive_ke``
and ``drive_kd`` as explicit torques is second order: the directly driven fish 6.8 %, 1.8 % and 0.45 % under a wave that
drives its joints into their hard limits). Explicit forces need ``dt sqrt(k / I) <= 1`` for each hinge spring
(:meth:`PhysicsModel.check_step`). Tried and rejected earlier: a linearly implicit drag per body (its 6 x 6 damping
matrix; the error doubled, the damping of a plate is set by the whole chain's inertia) and Heun's predictor-corrector
(-20 % error for 2x the cost).

Why not one of warp.sim's integrators:

* ``XPBDIntegrator`` sweeps all joints in parallel (Jacobi) and did not converge on the 6-plate chain: the same
  open-loop swim ended 0.23, 0.31 and 0.28 m along with 4, 8 and 16 iterations (dt = 5 ms), at 1.5-6 ms a step for
  100 fish; with relaxation 1.0 it diverged. Its unequal default relaxations (0.7 linear, 0.4 angular) also scale the
  two parts of one positional correction differently, which left a muscle-loaded hinge 0.12 rad off its static
  balance.
* ``FeatherstoneIntegrator`` is exact in joint space but took 6.3 ms a step for 100 fish (56 ms for 1024), its
  wrenches are about the world origin with the opposite sign, and child-link twists need rebuilding.
* ``SemiImplicitIntegrator``'s penalty joints blew up at 1/600 s with default gains.

The Gauss-Seidel sweep owns one copy per thread, converges along the chain in 2-4 passes, and costs a fraction of
either. Conventions of ``warp/sim/integrator.py::integrate_rigid_body``, pinned by ``tests/test_sim.py``:

* ``body_q[b]``: transform (position of the body origin, rotation xyzw), world frame.
* ``body_qd[b]``: (angular velocity, linear velocity of the centre of mass), world frame, rad/s and m/s.
* ``body_f[b]``: (torque about the centre of mass, force), world frame, N m and N. Cleared by us before each step.

Angular damping is zero: the water does the damping. Gravity acts on every body through the integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
from .kernels import articulation as articulation_kernels  # noqa: E402
from .kernels import joints as joint_kernels  # noqa: E402
from .transforms import quat_to_matrix  # noqa: E402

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
        drive_ke: Torsional stiffness toward the hinge's target angle, N m/rad (0: free hinge); the target is 0
            (a passive spring) unless a drive sets it. An explicit torque, like the muscles' forces (unless
            ``servo``): stable while ``dt sqrt(drive_ke / I) <= 1`` (``I``: the two bodies' reduced inertia about
            the hinge), which :meth:`PhysicsModel.check_step` enforces.
        drive_kd: Damping of the hinge's relative rotation, N m s/rad: an explicit torque ``-drive_kd dtheta/dt``
            (with ``drive_ke``, a PD servo toward the target); stable while ``drive_kd dt / I <= 0.5``.
        limit_ke: Stiffness of soft end stops beyond the limits, N m/rad; 0: hard limits (projected by the solver).
        limit_kd: Damping of the soft end stops, N m s/rad (only while in a stop; a stop never pulls).
        servo: Enforce ``drive_ke`` in the solver as a compliant constraint (XPBD, ``1 / drive_ke``) instead: stable
            at any stiffness, but backward Euler: first order, and its numerical damping (rate ~ ``omega^2 dt / 2``)
            shrinks with the step. ``drive_kd`` stays an explicit torque.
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
    limit_ke: float = 0.0
    limit_kd: float = 0.0
    servo: bool = False


@dataclass(frozen=True)
class IntegratorConfig:
    """Options of the time step.

    Attributes:
        iterations: Gauss-Seidel passes over each animat's hinges per step.
    """

    iterations: int = 4

    def __post_init__(self):
        if not isinstance(self.iterations, int) or isinstance(self.iterations, bool) or self.iterations < 1:
            raise ValueError(f"IntegratorConfig.iterations must be a positive integer, got {self.iterations!r}")


@dataclass
class PhysicsModel:
    """A finalized articulated model of ``copies`` identical animats and its time step.

    Attributes:
        model: The ``warp.sim.Model`` (bodies of copy ``c`` are ``c * bodies_per_copy + b``).
        config: Time-step options.
        copies: Number of replicated animats.
        bodies_per_copy: Bodies of one animat.
        hinges_per_copy: Hinges of one animat (the free root joint is not counted).
        body_mass: Mass per body of one copy, shape [bodies_per_copy], kg.
        body_volume: Volume per body of one copy, shape [bodies_per_copy], m^3.
        body_com: Centre of mass per body of one copy (body frame), shape [bodies_per_copy, 3], m.
        hinge_parent: Parent body per hinge (global index), int32 [copies * hinges_per_copy].
        hinge_child: Child body per hinge (global index), int32 [copies * hinges_per_copy].
        hinge_X_p: Hinge frame in the parent body's frame, transform [copies * hinges_per_copy].
        hinge_X_c: Hinge frame in the child body's frame, transform [copies * hinges_per_copy].
        hinge_axis: Hinge axis in the hinge frame, vec3 [copies * hinges_per_copy].
        hinge_lower: Lower angle limit, float32 [copies * hinges_per_copy], rad.
        hinge_upper: Upper angle limit, float32 [copies * hinges_per_copy], rad.
        hinge_stiffness: Explicit torsional stiffness toward the target, float32 [copies * hinges_per_copy], N m/rad.
        hinge_servo_ke: Servo stiffness toward the target, enforced by the solver, float32 [copies *
            hinges_per_copy], N m/rad.
        hinge_lambda: Scratch: accumulated servo multipliers of a step, float32 [copies * hinges_per_copy].
        hinge_target: Target angle (set by drives; 0 otherwise), float32 [copies * hinges_per_copy], rad.
        hinge_damping: Explicit damping of the relative rotation, float32 [copies * hinges_per_copy], N m s/rad.
        hinge_limit_ke: Soft end-stop stiffness (0: hard limits), float32 [copies * hinges_per_copy], N m/rad.
        hinge_limit_kd: Soft end-stop damping, float32 [copies * hinges_per_copy], N m s/rad.
        hinge_inertia: Reduced inertia of each hinge's two bodies about its axis through their centres of mass, numpy
            [hinges_per_copy], kg m^2 (the stability bound of the explicit hinge torques).
        body_qd_force: The twist at which a step evaluates velocity-dependent forces (see
            :meth:`record_force_velocity`), spatial_vector [body_count], world frame.
        body_qd_prev: Scratch: the twist the last step started from, spatial_vector [body_count].
        body_qd_last: Scratch: the twist the last step wrote, spatial_vector [body_count].
        body_dx: Scratch: summed position corrections of the centre of mass in a step, vec3 [body_count], m.
        body_dphi: Scratch: summed rotation corrections in a step (rotation vectors, world frame), vec3
            [body_count], rad.
        body_inv_inertia_w: Scratch: inverse inertia in world frame at the start of the projection, mat33
            [body_count], 1/(kg m^2).
        hinge_limit_lower: Host copy of the lower limits, numpy [copies * hinges_per_copy], rad.
        hinge_limit_upper: Host copy of the upper limits, numpy [copies * hinges_per_copy], rad.
    """

    model: object
    config: IntegratorConfig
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
    hinge_lower: wp.array
    hinge_upper: wp.array
    hinge_stiffness: wp.array
    hinge_servo_ke: wp.array
    hinge_lambda: wp.array
    hinge_target: wp.array
    hinge_damping: wp.array
    hinge_limit_ke: wp.array
    hinge_limit_kd: wp.array
    hinge_inertia: np.ndarray
    body_qd_force: wp.array
    body_qd_prev: wp.array
    body_qd_last: wp.array
    body_dx: wp.array
    body_dphi: wp.array
    body_inv_inertia_w: wp.array
    hinge_limit_lower: np.ndarray
    hinge_limit_upper: np.ndarray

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

    def check_step(self, dt: float) -> None:
        """Raises ValueError if a hinge's explicit spring, damping or end stop is too stiff for the step ``dt`` (s).

        The torques are explicit (symplectic Euler): stable for ``dt sqrt(k / I) < 2``; required here is ``<= 1``
        (and ``(drive_kd + limit_kd) dt / I <= 0.5``; the damping at the extrapolated twist is stable below 1) with
        ``I`` the reduced inertia of the hinge's two bodies about its axis, which is smaller than the inertia the chain
        presents, so the bound errs on the safe side.
        """
        nh = self.hinges_per_copy
        ke = self.hinge_stiffness.numpy()[:nh].astype(np.float64) + self.hinge_limit_ke.numpy()[:nh]
        kd = self.hinge_limit_kd.numpy()[:nh].astype(np.float64) + self.hinge_damping.numpy()[:nh]
        names = self.model.joint_name[1 : 1 + nh]
        for j in range(nh):
            inertia = self.hinge_inertia[j]
            if dt * math.sqrt(ke[j] / inertia) > 1.0 or kd[j] * dt / inertia > 0.5:
                k_max = inertia / dt**2
                dt_max = min(math.sqrt(inertia / max(ke[j], 1e-30)), 0.5 * inertia / max(kd[j], 1e-30))
                raise ValueError(
                    f"hinge '{names[j]}': stiffness {ke[j]:.4g} N m/rad (spring + end stop) and damping "
                    f"{kd[j]:.4g} N m s/rad (drive + end stop) are too stiff for the time step {dt:g} s (its bodies' "
                    f"reduced inertia about the hinge is {inertia:.3g} kg m^2): keep the stiffness <= {k_max:.4g} and "
                    f"the damping <= {0.5 * inertia / dt:.4g}, or take a step <= {0.999 * dt_max:.4g} s"
                )

    def reset_history(self) -> None:
        """Forgets the twists of earlier steps (the next step evaluates its forces at the state's twist)."""
        self.body_qd_prev.zero_()
        self.body_qd_last.zero_()

    def record_force_velocity(self, state) -> list:
        """The launch that writes :attr:`body_qd_force` for a step from ``state``, as ``wp.Launch`` objects.

        Velocity-dependent forces (water, muscles, end stops) read ``body_qd_force``, not ``state.body_qd``: see
        ``kernels/articulation.py::eval_force_velocity`` for why (the step becomes second order in them).
        """
        return [
            wp.launch(
                articulation_kernels.eval_force_velocity,
                dim=self.body_count,
                inputs=[state.body_qd, self.body_qd_last, self.body_qd_prev],
                outputs=[self.body_qd_force],
                device=self.device,
                record_cmd=True,
            )
        ]

    def record_hinge_torques(self, state, body_f) -> list:
        """The launch that adds the hinge springs' and soft end stops' torques of ``state`` to ``body_f``."""
        n = self.copies * self.hinges_per_copy
        if n == 0:
            return []
        return [
            wp.launch(
                joint_kernels.eval_hinge_torques,
                dim=n,
                inputs=[
                    state.body_q,
                    self.body_qd_force,
                    self.hinge_parent,
                    self.hinge_child,
                    self.hinge_X_p,
                    self.hinge_X_c,
                    self.hinge_axis,
                    self.hinge_stiffness,
                    self.hinge_target,
                    self.hinge_damping,
                    self.hinge_lower,
                    self.hinge_upper,
                    self.hinge_limit_ke,
                    self.hinge_limit_kd,
                ],
                outputs=[body_f],
                device=self.device,
                record_cmd=True,
            )
        ]

    def step(self, state_in, state_out, dt: float) -> None:
        """Advances ``state_in`` by ``dt`` seconds into ``state_out`` with the forces in ``state_in.body_f``."""
        for launch in self.record_step(state_in, state_out, dt):
            launch.launch()

    def record_step(self, state_in, state_out, dt: float) -> list:
        """The launches of one step from ``state_in`` to ``state_out``, as ``wp.Launch`` objects to replay."""
        m = self.model
        launches = [
            wp.launch(
                wp.sim.integrator.integrate_bodies,
                dim=m.body_count,
                inputs=[
                    state_in.body_q,
                    state_in.body_qd,
                    state_in.body_f,
                    m.body_com,
                    m.body_mass,
                    m.body_inertia,
                    m.body_inv_mass,
                    m.body_inv_inertia,
                    m.gravity,
                    0.0,
                    float(dt),
                ],
                outputs=[state_out.body_q, state_out.body_qd],
                device=self.device,
                record_cmd=True,
            )
        ]
        if self.hinges_per_copy == 0:
            launches.append(
                wp.launch(
                    articulation_kernels.store_twist,
                    dim=m.body_count,
                    inputs=[state_in.body_qd, state_out.body_qd],
                    outputs=[self.body_qd_prev, self.body_qd_last],
                    device=self.device,
                    record_cmd=True,
                )
            )
            return launches
        launches.append(
            wp.launch(
                articulation_kernels.solve_hinges,
                dim=self.copies,
                inputs=[
                    state_in.body_q,
                    state_in.body_qd,
                    m.body_com,
                    m.body_inv_mass,
                    m.body_inv_inertia,
                    self.hinge_parent,
                    self.hinge_child,
                    self.hinge_X_p,
                    self.hinge_X_c,
                    self.hinge_axis,
                    self.hinge_lower,
                    self.hinge_upper,
                    self.hinge_limit_ke,
                    self.hinge_servo_ke,
                    self.hinge_target,
                    self.hinges_per_copy,
                    self.bodies_per_copy,
                    self.config.iterations,
                    float(dt),
                ],
                outputs=[
                    self.hinge_lambda,
                    self.body_dx,
                    self.body_dphi,
                    self.body_inv_inertia_w,
                    state_out.body_q,
                    state_out.body_qd,
                    self.body_qd_prev,
                    self.body_qd_last,
                ],
                device=self.device,
                record_cmd=True,
            )
        )
        return launches


def _one_copy_builder(bodies: list[BodyDef], hinges: list[HingeDef]):
    builder = wp.sim.ModelBuilder(up_vector=UP, gravity=-9.81)
    mass, volume, com, all_props = [], [], [], []
    for i, body in enumerate(bodies):
        props = meshlib.mass_properties(body.mesh, body.density, name=f"body '{body.name}'")
        all_props.append(props)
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
    for h in hinges:
        xp = _hinge_frame(bodies[h.parent], h.anchor)
        xc = _hinge_frame(bodies[h.child], h.anchor)
        axis = np.asarray(h.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)  # hinge frames are world-aligned at rest: the axis stays in world terms
        # the joint is the articulation's record (and Newton's input one day); kernels/articulation.py enforces it
        builder.add_joint_revolute(
            parent=h.parent,
            child=h.child,
            parent_xform=xp,
            child_xform=xc,
            axis=wp.vec3(*axis),
            target_ke=h.drive_ke,
            target_kd=h.drive_kd,
            limit_lower=h.limit_lower,
            limit_upper=h.limit_upper,
            armature=0.0,  # the default 1e-2 kg m^2 dwarfs a plate's inertia (~1e-5)
            name=h.name,
        )
    return builder, np.array(mass), np.array(volume), np.array(com), all_props


def _reduced_inertia(bodies: list[BodyDef], props: list, hinge: HingeDef) -> float:
    """``1 / (1 / I_p + 1 / I_c)`` of the two bodies' inertias about the hinge axis through their centres of mass.

    A lower bound of the inertia that the hinge's relative rotation meets (two free bodies turning about their
    common centre of mass meet more; a chain more still), so a stability bound taken with it is on the safe side.
    """
    axis = np.asarray(hinge.axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    inv = 0.0
    for b in (hinge.parent, hinge.child):
        a_body = quat_to_matrix(bodies[b].rotation).T @ axis
        inv += 1.0 / float(a_body @ props[b].inertia @ a_body)
    return 1.0 / inv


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
        "body_inertia",
        "body_mass",
        "body_inv_inertia",
        "body_inv_mass",
        "body_com",
        "body_q",
        "body_qd",
        "body_name",
        "joint_type",
        "joint_enabled",
        "joint_X_p",
        "joint_X_c",
        "joint_q",
        "joint_qd",
        "joint_armature",
        "joint_axis",
        "joint_axis_dim",
        "joint_axis_mode",
        "joint_name",
        "joint_act",
        "joint_limit_lower",
        "joint_limit_upper",
        "joint_limit_ke",
        "joint_limit_kd",
        "joint_target_ke",
        "joint_target_kd",
        "joint_linear_compliance",
        "joint_angular_compliance",
    ]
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
        integrator: Time-step options.
    """
    if not isinstance(copies, (int, np.integer)) or copies < 1:
        raise ValueError(f"copies must be a positive integer, got {copies!r}")
    if not bodies:
        raise ValueError("bodies must hold at least one body")
    children = [h.child for h in hinges]
    if len(set(children)) != len(children) or 0 in children:
        raise ValueError("hinges: every body but the root (body 0) may be the child of at most one hinge")
    cfg = integrator or IntegratorConfig()
    one, mass, volume, com, props = _one_copy_builder(bodies, hinges)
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
    stiffness = np.tile([0.0 if h.servo else h.drive_ke for h in hinges], copies).astype(np.float32)
    servo_ke = np.tile([h.drive_ke if h.servo else 0.0 for h in hinges], copies).astype(np.float32)
    limit_ke = np.tile([h.limit_ke for h in hinges], copies).astype(np.float32)
    limit_kd = np.tile([h.limit_kd for h in hinges], copies).astype(np.float32)
    damping = np.tile([h.drive_kd for h in hinges], copies).astype(np.float32)
    for h in hinges:
        for field in ("drive_ke", "drive_kd", "limit_ke", "limit_kd"):
            value = getattr(h, field)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"hinge '{h.name}': {field} must be a non-negative finite number, got {value!r}")
    nh_all = max(nh * copies, 1)

    return PhysicsModel(
        model=model,
        config=cfg,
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
        hinge_lower=wp.array(lower.astype(np.float32), dtype=float, device=device),
        hinge_upper=wp.array(upper.astype(np.float32), dtype=float, device=device),
        hinge_stiffness=wp.array(stiffness, dtype=float, device=device),
        hinge_servo_ke=wp.array(servo_ke, dtype=float, device=device),
        hinge_lambda=wp.zeros(nh_all, dtype=float, device=device),
        hinge_target=wp.zeros(nh_all, dtype=float, device=device),
        hinge_damping=wp.array(damping, dtype=float, device=device),
        hinge_limit_ke=wp.array(limit_ke, dtype=float, device=device),
        hinge_limit_kd=wp.array(limit_kd, dtype=float, device=device),
        hinge_inertia=np.array([_reduced_inertia(bodies, props, h) for h in hinges]),
        body_qd_force=wp.zeros(model.body_count, dtype=wp.spatial_vector, device=device),
        body_qd_prev=wp.zeros(model.body_count, dtype=wp.spatial_vector, device=device),
        body_qd_last=wp.zeros(model.body_count, dtype=wp.spatial_vector, device=device),
        body_dx=wp.zeros(model.body_count, dtype=wp.vec3, device=device),
        body_dphi=wp.zeros(model.body_count, dtype=wp.vec3, device=device),
        body_inv_inertia_w=wp.zeros(model.body_count, dtype=wp.mat33, device=device),
        hinge_limit_lower=lower,
        hinge_limit_upper=upper,
    )
