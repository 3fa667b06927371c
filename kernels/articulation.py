"""Hinge constraints of each animat, projected Gauss-Seidel style (XPBD, Mueller et al. 2020), one thread per copy.

After warp.sim's unconstrained rigid-body step (``integrate_bodies``: forces, gravity, gyroscopic term), every
copy's hinges are projected in order, ``iterations`` times: the hinge points are pulled together, the hinge axes
aligned, the angle kept inside its hard limits, and servo hinges pulled toward their target (compliance
``1 / stiffness``). Then the velocities get the projection's change of pose divided by the step (XPBD's velocity
update). One thread owns all bodies of its copy, so the sweep is sequential along the chain (Gauss-Seidel), which
converges in a few passes where a parallel (Jacobi) sweep over all joints does not.

Second order. With the forces evaluated at the start of the step, this is SHAKE (Verlet with constraints), second
order in the positions, if nothing evaluates the end of the step. Three things did and made it first order (the
fish's distance curve under an open-loop wave: 3.5 % of the start distance off a run at a quarter of the step at
1.25 ms, and 7.1 % at 2.5 ms):

* passive hinge springs as compliant constraints (backward Euler): now explicit torques,
  ``joints.eval_hinge_torques``, with the other forces (servo drives, whose targets jump at every control step, stay
  compliant constraints: stable at any stiffness, first order);
* the hinge-point impulse turning the bodies about lever arms of the current iterate (the reaction force then points
  along the end-of-step geometry): the lever arms, inverse inertias and limit axes are now those of the start of
  the step;
* velocity-dependent forces at the velocity of the last step, half a step old (``eval_force_velocity``).

After: 3.2 % at 1.25 ms, 0.80 % at 0.625 ms, 13 % at 2.5 ms (ratio ~4 per halving). Compliant servo drives remain
first order; explicit (PD) drives are second order, even with the joints driven into their hard limits.

Poses are handled at the centre of mass: ``x = p + R com``. The velocity update adds the summed corrections (small
vectors, kept apart: ``body_dx`` and the rotation vectors ``body_dphi``) to the unconstrained step's twist rather
than differencing the poses before and after the step. In float32 a difference of positions carries the rounding of
the absolute position (``eps |x|``) divided by ``dt``, which grew as the step shrank and made a fish's path depend on
where in the world it swims (measured: final distance 1.22 m at the origin, 1.31 m 10 m away, dt 0.625 ms). A
difference of unit quaternions (0.1.0) carries ``eps`` divided by ``dt / 2`` into the angular velocity, a bias that
grew as the step shrank: a plate pair rolled by a torque and coasting in water ended 7.9e-3 (quaternion component)
apart after 0.5 s at 1.25 ms and 78 us (now 2.2e-4; ``tests/test_timestep.py``), and the runs at a quarter of the
step that the convergence figures compare with carried it (``scripts/timestep_study.py``, 10 s at 0.625 ms: the
directly driven fish under the 0.5, 2.5-Hz wave 2.4 % before, 0.89 % after).

The orientation follows the angular velocity. As the position is the start's plus the step's displacement (the
free one, then the corrections), each body's orientation is the start's turned by the step's rotation vector,
``phi = w dt + sum of corrections``, the way the integrator turns it (``turned``), so the velocity ``phi / dt``
turns the start orientation exactly into the end one. 0.2.0 instead composed each correction onto the iterate
(``q <- turn(dphi) q`` after the free turn) while adding it to the velocity: the two differ by the commutator
``dphi x w dt / 2``, and where a light body spins fast while its hinges correct it hard (a frog's foot and fin
under stiff muscles) the velocity no longer matched the motion and the chain gained energy until it blew up.
Measured at the CPU budget's 1.25-ms step: random networks of the frog with evolved muscles (stiffness up to 100
1/m, damping up to 2 s/m, natural length 0.8-1.2) failed in 29 of 300 with 0.2.0, 5 of 300 now; under random 0/1
commands with every muscle at k = 100 1/m and 0.8 of its natural length, 35 of 40 with 0.2.0, none now
(``tests/test_timestep.py``); 0.1.0's evolution runs lost 0.07 % of their evaluations, 0.2.0's 2-4 %. The
convergence figures above are unchanged (muscle fish 12.6 %, 3.2 %, 0.80 %; the direct fish's explicit drive 6.8 %,
1.8 %, 0.44 % at 2.5, 1.25 and 0.625 ms). What still fails is the top of the evolved muscle damping: under random
0/1 commands at 1.25 ms with every muscle at damping b (the scene's k and length), 0 of 40 copies fail up to b = 1
s/m, 2 at 1.5 and 2, 9 at 3; the explicit damping's hinge-level bound (``u b r^2 dt / I`` with the inertia of the
two sides about the hinge) reads only 0.2 at the ankle at b = 1.5, so it is not that bound alone.
"""

import warp as wp

from .joints import hinge_angle_of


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


@wp.kernel
def solve_hinges(
    body_q_prev: wp.array(dtype=wp.transform),
    body_qd_start: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    body_inv_mass: wp.array(dtype=float),
    body_inv_inertia: wp.array(dtype=wp.mat33),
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
    dt: float,
    # outputs
    hinge_lambda: wp.array(dtype=float),
    body_dx: wp.array(dtype=wp.vec3),
    body_dphi: wp.array(dtype=wp.vec3),
    body_inv_inertia_w: wp.array(dtype=wp.mat33),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_qd_prev: wp.array(dtype=wp.spatial_vector),
    body_qd_last: wp.array(dtype=wp.spatial_vector),
):
    n = wp.tid()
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
                w = mp + mc + wp.dot(rpn, Ip * rpn) + wp.dot(rcn, Ic * rcn)
                if w > 0.0:
                    imp = (-c / w) * nrm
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

            # 3. hard limits (soft ones are torques, see the module docstring), about the axis at the step's start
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

    # XPBD velocity update: the unconstrained step's twist plus the summed corrections over dt, linear and angular
    for k in range(bodies_per_copy):
        b = b0 + k
        omega = wp.spatial_top(body_qd[b]) + body_dphi[b] / dt
        qd = wp.spatial_vector(omega, wp.spatial_bottom(body_qd[b]) + body_dx[b] / dt)
        body_qd[b] = qd
        body_qd_prev[b] = body_qd_start[b]  # the history eval_force_velocity extrapolates from
        body_qd_last[b] = qd


@wp.kernel
def eval_force_velocity(
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_qd_last: wp.array(dtype=wp.spatial_vector),
    body_qd_prev: wp.array(dtype=wp.spatial_vector),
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
    qd = body_qd[b]
    last = body_qd_last[b]
    out = qd
    same = True
    for k in range(6):
        if qd[k] != last[k]:
            same = False
    if same:
        out = 1.5 * qd - 0.5 * body_qd_prev[b]
    body_qd_force[b] = out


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
