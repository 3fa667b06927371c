"""Hinge angles read from the maximal-coordinate state (XPBD keeps no joint coordinates of its own), and the
explicit hinge torques (springs toward a target, soft end stops): one thread per copy adds its hinges' torques in
order (no atomics: a fixed order on any device)."""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.func
def hinge_half_angle(q_parent: wp.quat, q_child: wp.quat, frame_p: wp.quat, frame_c: wp.quat, axis: wp.vec3):
    """The sine and cosine of half the hinge angle up to one positive factor: the relative rotation's component
    along ``axis`` (hinge frame) and its scalar part."""
    q_rel = wp.quat_inverse(q_parent * frame_p) * (q_child * frame_c)
    return wp.dot(wp.vec3(q_rel[0], q_rel[1], q_rel[2]), axis), q_rel[3]


@wp.func
def angle_of_half(s: float, c: float):
    """The signed angle (rad, in (-pi, pi]) whose half has the sine and cosine ``(s, c)`` up to a positive factor."""
    angle = 2.0 * wp.atan2(s, c)
    # the quaternion double cover
    if angle > wp.pi:
        angle = angle - 2.0 * wp.pi
    if angle <= -wp.pi:
        angle = angle + 2.0 * wp.pi
    return angle


@wp.func
def hinge_angle_of(q_parent: wp.quat, q_child: wp.quat, frame_p: wp.quat, frame_c: wp.quat, axis: wp.vec3):
    """Signed angle (rad, in (-pi, pi]) about ``axis`` (hinge frame) of the child's hinge frame relative to the
    parent's, from the bodies' rotations and the rotations of the hinge frames in them."""
    s, c = hinge_half_angle(q_parent, q_child, frame_p, frame_c, axis)
    return angle_of_half(s, c)


@wp.func
def hinge_angle(
    X_parent: wp.transform,
    X_child: wp.transform,
    X_p: wp.transform,
    X_c: wp.transform,
    axis: wp.vec3,
):
    """Signed angle (rad) of the child's hinge frame relative to the parent's, about ``axis`` (hinge frame)."""
    return hinge_angle_of(
        wp.transform_get_rotation(X_parent),
        wp.transform_get_rotation(X_child),
        wp.transform_get_rotation(X_p),
        wp.transform_get_rotation(X_c),
        axis,
    )


@wp.kernel
def eval_hinge_angles(
    body_q: wp.array(dtype=wp.transform),
    hinge_parent: wp.array(dtype=wp.int32),
    hinge_child: wp.array(dtype=wp.int32),
    hinge_X_p: wp.array(dtype=wp.transform),
    hinge_X_c: wp.array(dtype=wp.transform),
    hinge_axis: wp.array(dtype=wp.vec3),
    # outputs
    hinge_q: wp.array(dtype=float),
):
    tid = wp.tid()
    hinge_q[tid] = hinge_angle(
        body_q[hinge_parent[tid]], body_q[hinge_child[tid]], hinge_X_p[tid], hinge_X_c[tid], hinge_axis[tid]
    )


@wp.func
def eval_hinge_torque(
    tid: int,
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    hinge_parent: wp.array(dtype=wp.int32),
    hinge_child: wp.array(dtype=wp.int32),
    hinge_X_p: wp.array(dtype=wp.transform),
    hinge_X_c: wp.array(dtype=wp.transform),
    hinge_axis: wp.array(dtype=wp.vec3),
    hinge_stiffness: wp.array(dtype=float),
    hinge_target: wp.array(dtype=float),
    hinge_target_prev: wp.array(dtype=float),
    hinge_damping: wp.array(dtype=float),
    hinge_lower: wp.array(dtype=float),
    hinge_upper: wp.array(dtype=float),
    hinge_limit_ke: wp.array(dtype=float),
    hinge_limit_kd: wp.array(dtype=float),
    # outputs
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """Explicit hinge torques: the spring toward the target, the damping and, where a hinge has soft limits, the
    end stops.

    ``tau = ke (target - theta) - kd dtheta/dt`` (the target clamped to the limits; a PD servo where a drive sets
    the target), plus beyond a soft limit ``limit_ke (limit - theta) - limit_kd dtheta/dt``. Where the target jumped
    since the last step (``hinge_target_prev``) the spring pulls toward the mean of the two; where the previous target
    is NaN (the first step of an episode, from rest) the torque is halved. ``body_qd`` is the twist
    the step evaluates velocity-dependent forces at. The torque turns the child about the world hinge axis and the
    parent the other way: a pure couple, so it is the same about either centre of mass.
    """
    bp = hinge_parent[tid]
    bc = hinge_child[tid]
    qp = wp.transform_get_rotation(body_q[bp])
    qc = wp.transform_get_rotation(body_q[bc])
    fp = wp.transform_get_rotation(hinge_X_p[tid])
    theta = hinge_angle_of(qp, qc, fp, wp.transform_get_rotation(hinge_X_c[tid]), hinge_axis[tid])
    lower = hinge_lower[tid]
    upper = hinge_upper[tid]
    target = wp.clamp(hinge_target[tid], lower, upper)
    before = hinge_target_prev[tid]
    if before != hinge_target[tid] and not wp.isnan(before):
        target = 0.5 * (target + wp.clamp(before, lower, upper))  # a kick across the target's jump
    tau = hinge_stiffness[tid] * (target - theta)
    ke = hinge_limit_ke[tid]
    kd = hinge_damping[tid]
    a = wp.quat_rotate(qp * fp, hinge_axis[tid])
    rate = float(0.0)
    if kd > 0.0 or ke > 0.0:
        rate = wp.dot(a, wp.spatial_top(body_qd[bc]) - wp.spatial_top(body_qd[bp]))
    tau = tau - kd * rate
    if ke > 0.0 and (theta < lower or theta > upper):
        # a stop pushes and never pulls (the damping would pull on the way out, and hold the joint in the stop)
        if theta < lower:
            tau = tau + wp.max(ke * (lower - theta) - hinge_limit_kd[tid] * rate, 0.0)
        else:
            tau = tau + wp.min(ke * (upper - theta) - hinge_limit_kd[tid] * rate, 0.0)
    if wp.isnan(before):  # the first step from rest (held before): a half kick
        tau = 0.5 * tau
    if tau != 0.0:
        t = tau * a
        body_f[bc] = body_f[bc] + wp.spatial_vector(t, wp.vec3(0.0))
        body_f[bp] = body_f[bp] + wp.spatial_vector(-t, wp.vec3(0.0))


def _hinge_torques_kernel(masked: bool = False, module=None):
    """``eval_hinge_torques``; with ``masked`` thread ``c`` evaluates copy ``copy_list[c]`` (-1: none;
    ``kernels/impacts.py`` builds that one, in its ``module``: this one ignores ``copy_list``)."""

    def eval_hinge_torques(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        hinge_parent: wp.array(dtype=wp.int32),
        hinge_child: wp.array(dtype=wp.int32),
        hinge_X_p: wp.array(dtype=wp.transform),
        hinge_X_c: wp.array(dtype=wp.transform),
        hinge_axis: wp.array(dtype=wp.vec3),
        hinge_stiffness: wp.array(dtype=float),
        hinge_target: wp.array(dtype=float),
        hinge_target_prev: wp.array(dtype=float),
        hinge_damping: wp.array(dtype=float),
        hinge_lower: wp.array(dtype=float),
        hinge_upper: wp.array(dtype=float),
        hinge_limit_ke: wp.array(dtype=float),
        hinge_limit_kd: wp.array(dtype=float),
        hinges_per_copy: int,
        copy_list: wp.array(dtype=wp.int32),
        # outputs
        body_f: wp.array(dtype=wp.spatial_vector),
    ):
        """One thread per copy: its hinges' torques (``eval_hinge_torque``) in order, so each body's sum has a fixed
        order on any device."""
        c = wp.tid()
        if wp.static(masked):  # thread c: the c-th listed copy
            c = copy_list[c]
            if c < 0:
                return
        for k in range(hinges_per_copy):
            eval_hinge_torque(
                c * hinges_per_copy + k,
                body_q,
                body_qd,
                hinge_parent,
                hinge_child,
                hinge_X_p,
                hinge_X_c,
                hinge_axis,
                hinge_stiffness,
                hinge_target,
                hinge_target_prev,
                hinge_damping,
                hinge_lower,
                hinge_upper,
                hinge_limit_ke,
                hinge_limit_kd,
                body_f,
            )

    return wp.Kernel(eval_hinge_torques, key="eval_hinge_torques" + ("_masked" if masked else ""), module=module)


eval_hinge_torques = _hinge_torques_kernel()
