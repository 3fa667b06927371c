"""The one module that calls ``warp.sim`` (pinned ``warp-lang>=1.9.1,<1.10``): the model builder and the
unconstrained rigid-body step.

A later move to Newton (warp >= 1.17, spatial vectors ordered (linear, angular)) replaces this module only:
:func:`build_articulation` returns plain Warp arrays and :func:`integrate_bodies` one launch, and nothing else in
the package imports ``warp.sim``. Conventions of warp.sim 1.9's maximal-coordinate integrators, pinned by
``tests/test_sim.py``: ``body_q`` is the transform of the body origin (rotation xyzw); ``body_qd`` is (angular
velocity, velocity of the centre of mass), world frame; ``body_f`` is (torque about the centre of mass, force), world
frame. Gravity acts through the integrator; angular damping is zero (the water damps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import mesh as meshlib
from ..kernels.listed import listed_body

__all__ = ["UP", "Articulation", "HostCall", "Replay", "build_articulation", "integrate_bodies"]

wp.config.quiet = True  # no banner when the runtime initialises

#: World up axis (z-up, as MuJoCo and USD's ``upAxis = "Z"``).
UP = (0.0, 0.0, 1.0)
#: Gravity along -UP, m/s^2.
GRAVITY = 9.81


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


@dataclass
class Articulation:
    """What the builder made of ``copies`` identical animats (body ``c * bodies_per_copy + b``).

    Attributes:
        body_q: Rest transforms of the body origins, transform [B], world.
        body_com: Centres of mass in body coordinates, vec3 [B], m.
        body_mass: Masses, float32 [B], kg.
        body_inertia: Inertia about the centre of mass, body frame, mat33 [B], kg m^2.
        body_inv_mass: float32 [B], 1/kg.
        body_inv_inertia: mat33 [B], 1/(kg m^2).
        gravity: Gravity vector, m/s^2, world (3 floats).
        props: Mass properties of one copy's bodies (``mesh.MassProperties``), one per body.
        hinge_X_p: Hinge frames in the parent's frame, one copy, list of transforms.
        hinge_X_c: Hinge frames in the child's frame, one copy, list of transforms.
        hinge_axis: Hinge axes in the hinge frame, one copy, list of vec3.
    """

    body_q: wp.array
    body_com: wp.array
    body_mass: wp.array
    body_inertia: wp.array
    body_inv_mass: wp.array
    body_inv_inertia: wp.array
    gravity: tuple
    props: list
    hinge_X_p: list
    hinge_X_c: list
    hinge_axis: list


def _one_copy_builder(bodies, hinges):
    builder = wp.sim.ModelBuilder(up_vector=UP, gravity=-GRAVITY)
    props_all = []
    for i, body in enumerate(bodies):
        props = meshlib.mass_properties(body.mesh, body.density, name=f"body '{body.name}'")
        props_all.append(props)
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
    return builder, props_all


def _hinge_frame(body, anchor) -> wp.transform:
    """Hinge frame in a body's frame: at the anchor, rotated so that it is aligned with the parent's rest frame.

    Both bodies get frames whose world orientation at rest equals the parent's, so the hinge angle is 0 at rest.
    """
    q = wp.normalize(wp.quat(*[float(x) for x in body.rotation]))
    p_local = wp.quat_rotate_inv(q, wp.vec3(*[float(x) for x in anchor]) - wp.vec3(*[float(x) for x in body.position]))
    return wp.transform(p_local, wp.quat_inverse(q))


_TILED = (
    "body_inertia body_mass body_inv_inertia body_inv_mass body_com body_q body_qd body_name joint_type "
    "joint_enabled joint_X_p joint_X_c joint_q joint_qd joint_armature joint_axis joint_axis_dim joint_axis_mode "
    "joint_name joint_act joint_limit_lower joint_limit_upper joint_limit_ke joint_limit_kd joint_target_ke "
    "joint_target_kd joint_linear_compliance joint_angular_compliance"
).split()


def _replicate(one, copies: int):
    """Tiles a one-copy builder ``copies`` times (add_builder costs ~7 ms a copy; this is a few list operations)."""
    if copies == 1:
        return one
    big = wp.sim.ModelBuilder(up_vector=one.up_vector, gravity=one.gravity)
    nb, nj = one.body_count, one.joint_count
    for attr in _TILED:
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


def build_articulation(bodies, hinges, *, copies: int, device) -> Articulation:
    """Builds ``copies`` identical animats (``physics.model.BodyDef`` / ``HingeDef`` lists) on ``device``."""
    one, props = _one_copy_builder(bodies, hinges)
    big = _replicate(one, int(copies))
    big._ground_created = True  # no ground plane: its shape has body -1, which kernels over shapes must not write
    model = big.finalize(device=device)
    model.ground = False
    nh = len(hinges)
    return Articulation(
        body_q=model.state().body_q,
        body_com=model.body_com,
        body_mass=model.body_mass,
        body_inertia=model.body_inertia,
        body_inv_mass=model.body_inv_mass,
        body_inv_inertia=model.body_inv_inertia,
        gravity=tuple(float(g) for g in model.gravity),
        props=props,
        hinge_X_p=[one.joint_X_p[1 + j] for j in range(nh)],
        hinge_X_c=[one.joint_X_c[1 + j] for j in range(nh)],
        hinge_axis=[one.joint_axis[one.joint_axis_start[1 + j]] for j in range(nh)],
    )


@wp.kernel(enable_backward=False, module="unique")
def integrate_bodies_masked(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_f: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    body_inertia: wp.array(dtype=wp.mat33),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.mat33),
    gravity: wp.vec3,
    dt: float,
    copy_list: wp.array(dtype=wp.int32),
    bodies_per_copy: int,
    # outputs
    body_q_new: wp.array(dtype=wp.transform),
    body_qd_new: wp.array(dtype=wp.spatial_vector),
):
    """warp.sim's ``integrate_bodies`` (its ``integrate_rigid_body``, no angular damping) for the listed copies'
    bodies: thread ``b`` steps body ``b % bodies_per_copy`` of copy ``copy_list[b // bodies_per_copy]`` (-1: none);
    the others' outputs are left as they were (refined impacts' substeps)."""
    b = listed_body(copy_list, wp.tid(), bodies_per_copy)
    if b < 0:
        return
    q_new, qd_new = wp.sim.integrator.integrate_rigid_body(
        body_q[b], body_qd[b], body_f[b], body_com[b], body_inertia[b], body_inv_mass[b], body_inv_inertia[b],
        gravity, 0.0, dt,
    )
    body_q_new[b] = q_new
    body_qd_new[b] = qd_new


def integrate_bodies(model, state_in, state_out, dt: float, *, record: bool, mask=None) -> wp.Launch | None:
    """warp.sim's unconstrained step of every body (forces in ``state_in.body_f``, gravity, gyroscopic term,
    symplectic Euler) from ``state_in`` into ``state_out``; with ``record`` the launch is returned, not run. With
    ``mask`` (``ImpactSplit.copy_list``, int32 [copies]: the copies to step, then -1) only the listed copies' bodies
    are stepped, bit for bit as without."""
    if mask is not None:
        return wp.launch(
            integrate_bodies_masked,
            dim=model.body_count,
            inputs=[state_in.body_q, state_in.body_qd, state_in.body_f, model.body_com, model.body_inertia,
                    model.body_inv_mass, model.body_inv_inertia, wp.vec3(*model.gravity), float(dt), mask,
                    model.bodies_per_copy],
            outputs=[state_out.body_q, state_out.body_qd],
            device=model.device,
            record_cmd=record,
        )
    return wp.launch(
        wp.sim.integrator.integrate_bodies,
        dim=model.body_count,
        inputs=[
            state_in.body_q,
            state_in.body_qd,
            state_in.body_f,
            model.body_com,
            model.body_mass,
            model.body_inertia,
            model.body_inv_mass,
            model.body_inv_inertia,
            wp.vec3(*model.gravity),
            0.0,
            float(dt),
        ],
        outputs=[state_out.body_q, state_out.body_qd],
        device=model.device,
        record_cmd=record,
    )


class HostCall:
    """A host call among recorded launches: ``.launch()`` runs ``fn(*args)``."""

    def __init__(self, fn, *args):
        self.fn, self.args = fn, args

    def launch(self):
        self.fn(*self.args)


class Replay:
    """Recorded launches (``wp.Launch``, or anything with ``.launch()``) replayed in order by :meth:`run`.

    On the CPU Warp's ``Launch.launch()`` builds a new ctypes argument type and struct at every call (~30 us, most of
    a small launch); here each CPU launch's struct is built once and its kernel entry called directly with it: the
    same entry and the same argument values, so results are bit for bit those of ``.launch()``. The arrays bound at
    recording must stay alive (they do: the states and scratch arrays live as long as their model). Anything else
    (a CUDA launch, a host call) replays through its own ``.launch()``.
    """

    def __init__(self, launches):
        #: One no-argument call per launch; a CPU launch's call has the launch's ``bounds`` (its dimensions).
        self.calls = [_replayer(x) for x in launches]

    def run(self) -> None:
        for call in self.calls:
            call()


def _replayer(launch):
    """A no-argument call that replays ``launch``."""
    import ctypes

    if not isinstance(launch, wp.Launch) or not launch.device.is_cpu or launch.adjoint:
        return launch.launch
    kernel, params = launch.kernel, launch.params
    fields = [(arg.label, type(params[1 + i])) for i, arg in enumerate(kernel.adj.args)]
    args = type("ArgsStruct", (ctypes.Structure,), {"_fields_": fields})()
    for i, (name, _kind) in enumerate(fields):
        setattr(args, name, params[1 + i])
    forward, bounds, ref = launch.hooks.forward, params[0], ctypes.byref(args)
    keep = (launch, args)  # the struct and the launch's own parameters outlive the call

    def call():
        forward(bounds, ref)
        return keep

    call.bounds = bounds  # the launch's dimensions, which a replay may change (``physics.impacts``)
    return call
