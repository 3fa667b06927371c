"""Hinge angles read from the maximal-coordinate state (XPBD keeps no joint coordinates of its own)."""

import warp as wp


@wp.func
def hinge_angle_of(q_parent: wp.quat, q_child: wp.quat, frame_p: wp.quat, frame_c: wp.quat, axis: wp.vec3):
    """Signed angle (rad, in (-pi, pi]) about ``axis`` (hinge frame) of the child's hinge frame relative to the
    parent's, from the bodies' rotations and the rotations of the hinge frames in them."""
    q_rel = wp.quat_inverse(q_parent * frame_p) * (q_child * frame_c)
    s = wp.dot(wp.vec3(q_rel[0], q_rel[1], q_rel[2]), axis)
    angle = 2.0 * wp.atan2(s, q_rel[3])
    # the quaternion double cover
    if angle > wp.pi:
        angle = angle - 2.0 * wp.pi
    if angle <= -wp.pi:
        angle = angle + 2.0 * wp.pi
    return angle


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
