"""Hinge constraints of each animat, projected Gauss-Seidel style (XPBD, Mueller et al. 2020), one thread per copy.

:func:`solve_hinges` follows warp.sim's unconstrained step (``physics.backend.integrate_bodies``): ``iterations``
times, each hinge of the copy in order has its hinge points pulled together, its axes aligned, its angle kept inside
its hard limits and, for a servo hinge, its angle pulled toward the target (compliance ``1 / stiffness``); passive
springs and soft end stops are explicit torques (``joints.eval_hinge_torques``). Lever arms, inverse inertias and
limit axes are the step's start's (SHAKE). Poses are handled at the centre of mass; each orientation is the start's
turned by the step's rotation vector (free turn plus corrections, as the integrator turns it) and each twist is the
free step's plus the summed corrections over ``dt``, so ``phi / dt`` turns the start orientation into the end one.
The twist history it stores (:func:`store_twist` without hinges) is what :func:`eval_force_velocity` extrapolates.
Second order where nothing impacts; servo drives are first order. Why, and measurements: ``docs/design/physics.md``.
"""

import warp as wp

from .joints import hinge_angle_of
from .listed import listed_body

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.func
def com_of(X: wp.transform, com: wp.vec3):
    return wp.transform_point(X, com)


@wp.func
def inv_inertia_world(q: wp.quat, inv_inertia_body: wp.mat33):
    R = wp.quat_to_matrix(q)
    return R * inv_inertia_body * wp.transpose(R)


@wp.func
def turned(q0: wp.quat, phi: wp.vec3):
    """``q0`` turned by the step's rotation vector ``phi`` (world frame) as warp.sim's integrator turns it:
    ``normalize(q0 + [phi, 0] q0 / 2)``."""
    # normalised after the product, as the integrator does: a turn normalised first has w = 1 to float32 rounding
    # for |phi| < 7e-4 rad, and its product with q0 a norm above 1 by |phi|^2 / 8, always in the same direction
    return wp.normalize(wp.quat(0.5 * phi[0], 0.5 * phi[1], 0.5 * phi[2], 1.0) * q0)


@wp.func
def turn_pair(
    q0p: wp.quat,
    q0c: wp.quat,
    phip: wp.vec3,
    phic: wp.vec3,
    dphip: wp.vec3,
    dphic: wp.vec3,
    Ip: wp.mat33,
    Ic: wp.mat33,
    n: wp.vec3,
    lam: float,
):
    """An angular correction ``lam`` about ``n`` shared by parent and child by their inverse inertias: added to
    each body's corrections ``dphi``, and both orientations turned from the step's start by the step's rotation
    vector ``phi + dphi``."""
    dphip = dphip - lam * (Ip * n)
    dphic = dphic + lam * (Ic * n)
    return turned(q0p, phip + dphip), turned(q0c, phic + dphic), dphip, dphic


@wp.func
def store_projected_twist(
    b: int,
    dt: float,
    body_dx: wp.array(dtype=wp.vec3),
    body_dphi: wp.array(dtype=wp.vec3),
    body_qd_start: wp.array(dtype=wp.spatial_vector),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_qd_prev: wp.array(dtype=wp.spatial_vector),
    body_qd_last: wp.array(dtype=wp.spatial_vector),
):
    """The XPBD velocity update of body ``b``: the unconstrained step's twist plus the summed corrections over ``dt``,
    linear and angular; with the twist history :func:`eval_force_velocity` extrapolates from (both projections)."""
    omega = wp.spatial_top(body_qd[b]) + body_dphi[b] / dt
    qd = wp.spatial_vector(omega, wp.spatial_bottom(body_qd[b]) + body_dx[b] / dt)
    body_qd[b] = qd
    body_qd_prev[b] = body_qd_start[b]
    body_qd_last[b] = qd


def _hinge_solver(added_mass: bool, masked: bool = False, module=None):
    """``solve_hinges`` (scalar inverse masses) or, with ``added_mass``, ``solve_hinges_added_mass`` (3x3); with
    ``masked`` thread ``n`` solves copy ``copy_list[n]`` (-1: none; ``kernels/impacts.py`` builds those, in its
    ``module``: the unmasked kernels ignore ``copy_list`` and compile without it)."""

    def solve_hinges(
        body_q_prev: wp.array(dtype=wp.transform),
        body_qd_start: wp.array(dtype=wp.spatial_vector),
        body_com: wp.array(dtype=wp.vec3),
        body_inv_mass: wp.array(dtype=float),
        body_inv_inertia: wp.array(dtype=wp.mat33),
        body_eff_inv_mass: wp.array(dtype=wp.mat33),
        hinge_parent: wp.array(dtype=wp.int32),
        hinge_child: wp.array(dtype=wp.int32),
        hinge_X_p: wp.array(dtype=wp.transform),
        hinge_X_c: wp.array(dtype=wp.transform),
        hinge_axis: wp.array(dtype=wp.vec3),
        hinge_lower: wp.array(dtype=float),
        hinge_upper: wp.array(dtype=float),
        hinge_limit_ke: wp.array(dtype=float),
        hinge_servo_ke: wp.array(dtype=float),
        hinge_target: wp.array(dtype=float),
        hinges_per_copy: int,
        bodies_per_copy: int,
        iterations: int,
        copy_list: wp.array(dtype=wp.int32),
        dt: float,
        # outputs
        hinge_lambda: wp.array(dtype=float),
        body_dx: wp.array(dtype=wp.vec3),
        body_dphi: wp.array(dtype=wp.vec3),
        body_inv_inertia_w: wp.array(dtype=wp.mat33),
        body_inv_mass_w: wp.array(dtype=wp.mat33),
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_prev: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
    ):
        n = wp.tid()
        if wp.static(masked):  # thread n: the n-th listed copy
            n = copy_list[n]
            if n < 0:
                return
        h0 = n * hinges_per_copy
        for h in range(hinges_per_copy):
            hinge_lambda[h0 + h] = 0.0
        b0 = n * bodies_per_copy
        for k in range(bodies_per_copy):
            body_dx[b0 + k] = wp.vec3(0.0)
            body_dphi[b0 + k] = wp.vec3(0.0)
            body_inv_inertia_w[b0 + k] = inv_inertia_world(
                wp.transform_get_rotation(body_q_prev[b0 + k]), body_inv_inertia[b0 + k]
            )
            if wp.static(added_mass):
                body_inv_mass_w[b0 + k] = inv_inertia_world(
                    wp.transform_get_rotation(body_q_prev[b0 + k]), body_eff_inv_mass[b0 + k]
                )

        for _it in range(iterations):
            for h in range(hinges_per_copy):
                j = h0 + h
                bp = hinge_parent[j]
                bc = hinge_child[j]
                Xp = body_q[bp]
                Xc = body_q[bc]
                cp = body_com[bp]
                cc = body_com[bc]
                qp = wp.transform_get_rotation(Xp)
                qc = wp.transform_get_rotation(Xc)
                xp = com_of(Xp, cp)
                xc = com_of(Xc, cc)
                mp = body_inv_mass[bp]
                mc = body_inv_mass[bc]
                Mp = wp.mat33(0.0)
                Mc = wp.mat33(0.0)
                if wp.static(added_mass):
                    Mp = body_inv_mass_w[bp]
                    Mc = body_inv_mass_w[bc]
                Ip = body_inv_inertia_w[bp]
                Ic = body_inv_inertia_w[bc]
                fp = wp.transform_get_rotation(hinge_X_p[j])
                fc = wp.transform_get_rotation(hinge_X_c[j])
                dxp = wp.vec3(0.0)
                dxc = wp.vec3(0.0)
                # the step's rotation vector so far (the free turn and the corrections of earlier hinges) and this
                # hinge's corrections: each turn sets the orientation from the step's start anew
                q0p = wp.transform_get_rotation(body_q_prev[bp])
                q0c = wp.transform_get_rotation(body_q_prev[bc])
                phip = wp.spatial_top(body_qd[bp]) * dt + body_dphi[bp]
                phic = wp.spatial_top(body_qd[bc]) * dt + body_dphi[bc]
                dphip = wp.vec3(0.0)
                dphic = wp.vec3(0.0)

                # 1. hinge points coincide
                Pp = wp.transform_point(Xp, wp.transform_get_translation(hinge_X_p[j]))
                Pc = wp.transform_point(Xc, wp.transform_get_translation(hinge_X_c[j]))
                d = Pc - Pp
                c = wp.length(d)
                if c > 1.0e-9:
                    nrm = d / c
                    # lever arms at the start of the step (SHAKE): the impulse's direction must not follow the iterate
                    rp = wp.quat_rotate(q0p, wp.transform_get_translation(hinge_X_p[j]) - cp)
                    rc = wp.quat_rotate(q0c, wp.transform_get_translation(hinge_X_c[j]) - cc)
                    rpn = wp.cross(rp, nrm)
                    rcn = wp.cross(rc, nrm)
                    w = float(0.0)
                    if wp.static(added_mass):  # the impulse's weight and moves with 3x3 inverse masses
                        w = wp.dot(nrm, Mp * nrm) + wp.dot(nrm, Mc * nrm)
                        w = w + wp.dot(rpn, Ip * rpn) + wp.dot(rcn, Ic * rcn)
                    else:
                        w = mp + mc + wp.dot(rpn, Ip * rpn) + wp.dot(rcn, Ic * rcn)
                    if w > 0.0:
                        imp = (-c / w) * nrm
                        if wp.static(added_mass):
                            dxp = -(Mp * imp)
                            dxc = Mc * imp
                        else:
                            dxp = -mp * imp
                            dxc = mc * imp
                        xp = xp + dxp
                        xc = xc + dxc
                        dphip = dphip - Ip * wp.cross(rp, imp)
                        dphic = dphic + Ic * wp.cross(rc, imp)
                        qp = turned(q0p, phip + dphip)
                        qc = turned(q0c, phic + dphic)

                # 2. hinge axes aligned: turn the child's axis onto the parent's
                axis = hinge_axis[j]
                ap = wp.quat_rotate(qp * fp, axis)
                ac = wp.quat_rotate(qc * fc, axis)
                cr = wp.cross(ac, ap)
                s = wp.length(cr)
                if s > 1.0e-9:
                    nrm = cr / s
                    angle = wp.atan2(s, wp.dot(ac, ap))
                    w = wp.dot(nrm, Ip * nrm) + wp.dot(nrm, Ic * nrm)
                    if w > 0.0:
                        qp, qc, dphip, dphic = turn_pair(q0p, q0c, phip, phic, dphip, dphic, Ip, Ic, nrm, angle / w)

                # 3. hard limits (soft ones are torques, joints.eval_hinge_torques), about the axis at the step's start
                ap = wp.quat_rotate(q0p * fp, axis)
                w = wp.dot(ap, Ip * ap) + wp.dot(ap, Ic * ap)
                if w > 0.0:
                    theta = hinge_angle_of(qp, qc, fp, fc, axis)
                    hard = hinge_limit_ke[j] == 0.0
                    corr = float(0.0)
                    if hard and theta < hinge_lower[j]:
                        corr = (hinge_lower[j] - theta) / w
                    elif hard and theta > hinge_upper[j]:
                        corr = (hinge_upper[j] - theta) / w
                    else:
                        ke = hinge_servo_ke[j]
                        if ke > 0.0:
                            target = wp.clamp(hinge_target[j], hinge_lower[j], hinge_upper[j])
                            alpha = 1.0 / (ke * dt * dt)
                            lam = hinge_lambda[j]
                            dlam = (target - theta - alpha * lam) / (w + alpha)
                            hinge_lambda[j] = lam + dlam
                            corr = dlam
                    if corr != 0.0:
                        qp, qc, dphip, dphic = turn_pair(q0p, q0c, phip, phic, dphip, dphic, Ip, Ic, ap, corr)

                body_q[bp] = wp.transform(xp - wp.quat_rotate(qp, cp), qp)
                body_q[bc] = wp.transform(xc - wp.quat_rotate(qc, cc), qc)
                body_dx[bp] = body_dx[bp] + dxp
                body_dx[bc] = body_dx[bc] + dxc
                body_dphi[bp] = body_dphi[bp] + dphip
                body_dphi[bc] = body_dphi[bc] + dphic

        for k in range(bodies_per_copy):
            store_projected_twist(b0 + k, dt, body_dx, body_dphi, body_qd_start, body_qd, body_qd_prev, body_qd_last)

    key = "solve_hinges_added_mass" if added_mass else "solve_hinges"
    return wp.Kernel(solve_hinges, key=key + ("_masked" if masked else ""), module=module)


#: The projection with scalar inverse masses (``body_eff_inv_mass`` and ``body_inv_mass_w`` unread) and, for a
#: model with added mass, with each body's effective inverse mass ``(m 1 + A)^-1`` as a 3x3 matrix turned into the
#: world frame at the step's start as the inverse inertia is (``body_inv_inertia`` then holds ``(I + D)^-1``, and
#: ``body_inv_mass`` is unread): the hinge-point impulse moves a body by ``M^-1 imp`` and weighs ``n . M^-1 n``.
solve_hinges = _hinge_solver(False)
solve_hinges_added_mass = _hinge_solver(True)


@wp.func
def written_by_last_step(qd: wp.spatial_vector, last: wp.spatial_vector):
    """Whether a body's twist ``qd`` is the one the last step wrote (``last``): else it was set from outside (a reset,
    a frozen copy, a test) and the twist history is not valid."""
    same = True
    for k in range(6):
        if qd[k] != last[k]:
            same = False
    return same


def _force_velocity_kernel(masked: bool = False, module=None):
    """``eval_force_velocity``; with ``masked`` thread ``b`` reads body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; ``kernels/impacts.py`` builds that one, in its ``module``: this one
    ignores ``copy_list``)."""

    def eval_force_velocity(
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
        body_qd_prev: wp.array(dtype=wp.spatial_vector),
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_qd_force: wp.array(dtype=wp.spatial_vector),
    ):
        """The twist at which a step evaluates velocity-dependent forces (drag, muscle and end-stop damping).

        The step is symplectic Euler: the velocity it carries is the mean over the last step, ``v(t - dt/2)``, half a
        step behind the positions. Forces at that velocity make the scheme first order (the drag of a plate in free
        decay: 0.33 mm off a fine run after 1 s at 1.25 ms). Extrapolated to the step's start, ``1.5 v(t - dt/2) -
        0.5 v(t - 3 dt/2)`` (second order, stable for drag rates ``< 1 / dt``), the same decay is 0.004 mm off.
        ``body_qd_last`` and ``body_qd_prev`` are the twists the last step wrote and started from: if the state's twist
        is not the one the last step wrote (set from outside: a reset, a frozen copy, a test), there is no valid history
        and the twist is used as it is. Writes nothing else, so it may be called any number of times between steps.
        """
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        qd = body_qd[b]
        out = qd
        if written_by_last_step(qd, body_qd_last[b]):
            out = 1.5 * qd - 0.5 * body_qd_prev[b]
        body_qd_force[b] = out

    return wp.Kernel(eval_force_velocity, key="eval_force_velocity" + ("_masked" if masked else ""), module=module)


eval_force_velocity = _force_velocity_kernel()


@wp.kernel
def store_twist(
    body_qd_start: wp.array(dtype=wp.spatial_vector),
    body_qd: wp.array(dtype=wp.spatial_vector),
    # outputs
    body_qd_prev: wp.array(dtype=wp.spatial_vector),
    body_qd_last: wp.array(dtype=wp.spatial_vector),
):
    """Keeps the twists a step started from and wrote (models without hinges; ``solve_hinges`` does it for the
    others)."""
    b = wp.tid()
    body_qd_prev[b] = body_qd_start[b]
    body_qd_last[b] = body_qd[b]
