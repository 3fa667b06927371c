"""Photo sensors (eyes): the signed angle to the light and the light's intensity, for every eye of every copy."""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.kernel
def eval_eyes(
    body_q: wp.array(dtype=wp.transform),
    eye_body: wp.array(dtype=wp.int32),
    eye_point: wp.array(dtype=wp.vec3),
    eye_direction: wp.array(dtype=wp.vec3),
    eye_ref_distance: wp.array(dtype=float),
    eye_copy: wp.array(dtype=wp.int32),
    light: wp.array(dtype=wp.vec3),
    # outputs
    eye_angle: wp.array(dtype=float),
    eye_intensity: wp.array(dtype=float),
):
    """Angle (rad, in (-pi, pi]) from the viewing direction to the light, positive counter-clockwise about the
    body's up axis (its local +z), and intensity ``1 / (1 + (d / d_ref)^2)``."""
    tid = wp.tid()
    X = body_q[eye_body[tid]]
    rot = wp.transform_get_rotation(X)
    p = wp.transform_point(X, eye_point[tid])
    view = wp.quat_rotate(rot, eye_direction[tid])
    up = wp.quat_rotate(rot, wp.vec3(0.0, 0.0, 1.0))
    to_light = light[eye_copy[tid]] - p
    d = wp.length(to_light)
    eye_angle[tid] = wp.atan2(wp.dot(wp.cross(view, to_light), up), wp.dot(view, to_light))
    s = d / eye_ref_distance[tid]
    eye_intensity[tid] = 1.0 / (1.0 + s * s)
