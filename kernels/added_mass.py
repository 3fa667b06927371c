"""Added mass of the water (``[water] added_mass``): the bodies' step and hinge projection with each body's effective
3x3 mass and inertia (own plus added, body frame, turned into the world frame each step), the velocity-dependent
Kirchhoff terms that come with the added mass, and the explicit force that was rejected (kept for its demonstration).

:func:`integrate_bodies_added_mass` is warp.sim's ``integrate_bodies`` with ``(m 1 + A)^-1`` and ``(I + D)^-1`` in
place of the scalar inverse mass and the inverse inertia; the hinge projection's variant with the inverse masses as
world-frame 3x3 matrices is ``articulation.solve_hinges_added_mass`` (the same source, compiled with 3x3 masses).
Used only with added mass on, so the default path keeps its kernels and its bits. Formulas and measurements:
``docs/design/added_mass.md``.
"""

import warp as wp

from .listed import listed_body

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


def _integrate_added_mass_kernel(masked: bool = False, module=None):
    """``integrate_bodies_added_mass``; with ``masked`` thread ``b`` steps body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; ``kernels/impacts.py`` builds that one, in its ``module``: this one
    ignores ``copy_list``)."""

    def integrate_bodies_added_mass(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_f: wp.array(dtype=wp.spatial_vector),
        body_com: wp.array(dtype=wp.vec3),
        body_mass: wp.array(dtype=float),
        body_inertia: wp.array(dtype=wp.mat33),
        body_eff_inv_mass: wp.array(dtype=wp.mat33),
        body_eff_inv_inertia: wp.array(dtype=wp.mat33),
        gravity: wp.vec3,
        dt: float,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_q_new: wp.array(dtype=wp.transform),
        body_qd_new: wp.array(dtype=wp.spatial_vector),
    ):
        """One unconstrained symplectic-Euler step per body with its effective mass ``m 1 + A`` and inertia
        ``I + D`` (body frame): ``v1 = v0 + R (m 1 + A)^-1 R^T (f + m g) dt`` (gravity acts on the body's own mass;
        buoyancy is the water's pressure), ``w1 = R (wb + (I + D)^-1 (R^T t - wb x I wb) dt)`` (the body's own
        gyroscopic term, as warp.sim's; the added inertia's is a Kirchhoff term, :func:`eval_added_mass_forces`),
        turned as warp.sim turns."""
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        q = body_q[b]
        qd = body_qd[b]
        f = body_f[b]
        com = body_com[b]
        x0 = wp.transform_get_translation(q)
        r0 = wp.transform_get_rotation(q)
        w0 = wp.spatial_top(qd)
        v0 = wp.spatial_bottom(qd)
        x_com = x0 + wp.quat_rotate(r0, com)
        fb = wp.quat_rotate_inv(r0, wp.spatial_bottom(f) + body_mass[b] * gravity)
        v1 = v0 + wp.quat_rotate(r0, body_eff_inv_mass[b] * fb) * dt
        x1 = x_com + v1 * dt
        wb = wp.quat_rotate_inv(r0, w0)
        tb = wp.quat_rotate_inv(r0, wp.spatial_top(f)) - wp.cross(wb, body_inertia[b] * wb)
        w1 = wp.quat_rotate(r0, wb + body_eff_inv_inertia[b] * tb * dt)
        r1 = wp.normalize(r0 + wp.quat(w1, 0.0) * r0 * 0.5 * dt)
        body_q_new[b] = wp.transform(x1 - wp.quat_rotate(r1, com), r1)
        body_qd_new[b] = wp.spatial_vector(w1, v1)

    key = "integrate_bodies_added_mass" + ("_masked" if masked else "")
    return wp.Kernel(integrate_bodies_added_mass, key=key, module=module)


integrate_bodies_added_mass = _integrate_added_mass_kernel()


def _added_mass_forces_kernel(masked: bool = False, module=None):
    """``eval_added_mass_forces``; with ``masked`` thread ``b`` evaluates body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; ``kernels/impacts.py`` builds that one, in its ``module``: this one
    ignores ``copy_list``)."""

    def eval_added_mass_forces(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_added_mass: wp.array(dtype=wp.mat33),
        body_added_inertia: wp.array(dtype=wp.mat33),
        current: wp.vec3,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_f: wp.array(dtype=wp.spatial_vector),
    ):
        """Adds the Kirchhoff terms of the water's reaction ``-d/dt (M_a v)`` other than ``-M_a dv/dt`` (which is
        implicit, in the effective mass): with ``A``, ``D`` in the world frame (``R A R^T``), the angular velocity ``w``
        and the velocity ``v`` relative to the (uniform, steady) current, the force ``-w x (A v) + A (w x v)`` and the
        torque ``-w x (D w) - v x (A v)`` (the last is Munk's moment)."""
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        rot = wp.transform_get_rotation(body_q[b])
        A = body_added_mass[b]
        D = body_added_inertia[b]
        w = wp.spatial_top(body_qd[b])
        v = wp.spatial_bottom(body_qd[b]) - current
        # R A R^T x as R (A (R^T x)): matrix-vector products only (Warp's mat33 * mat33 sums with fmaf, a library call
        # on its CPU target; docs/design/throughput.md, "0.7.0")
        p = wp.quat_rotate(rot, A * wp.quat_rotate_inv(rot, v))
        force = wp.quat_rotate(rot, A * wp.quat_rotate_inv(rot, wp.cross(w, v))) - wp.cross(w, p)
        torque = -wp.cross(w, wp.quat_rotate(rot, D * wp.quat_rotate_inv(rot, w))) - wp.cross(v, p)
        body_f[b] = body_f[b] + wp.spatial_vector(torque, force)

    key = "eval_added_mass_forces" + ("_masked" if masked else "")
    return wp.Kernel(eval_added_mass_forces, key=key, module=module)


eval_added_mass_forces = _added_mass_forces_kernel()


@wp.kernel
def eval_added_mass_explicit(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_qd_prev: wp.array(dtype=wp.spatial_vector),
    body_added_mass: wp.array(dtype=wp.mat33),
    body_added_inertia: wp.array(dtype=wp.mat33),
    dt: float,
    # outputs
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """The rejected alternative: the added mass as a force from the last step's acceleration,
    ``-(A, D) (qd - qd_prev) / dt`` (world frame). Unstable once the added mass exceeds the body's own (the
    acceleration's error is multiplied by ``-A / m`` every step); used by its demonstration only."""
    b = wp.tid()
    rot = wp.transform_get_rotation(body_q[b])
    a = (body_qd[b] - body_qd_prev[b]) / dt
    force = -wp.quat_rotate(rot, body_added_mass[b] * wp.quat_rotate_inv(rot, wp.spatial_bottom(a)))
    torque = -wp.quat_rotate(rot, body_added_inertia[b] * wp.quat_rotate_inv(rot, wp.spatial_top(a)))
    body_f[b] = body_f[b] + wp.spatial_vector(torque, force)
