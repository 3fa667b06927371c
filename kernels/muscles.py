"""Muscle forces (paper eqs 4-10) and direct joint-drive targets.

Every muscle is a path of attachment points on bodies (origin, optional via points, insertion); its length is the
sum of the segment lengths and its tension ``F`` pulls each segment's two ends toward each other. One thread per
copy takes its muscles in order (no atomics: a fixed order on any device); wrenches are added to ``body_f`` as
(torque about the centre of mass, force), world frame.
``MUSCLE_SPRING`` (eqs 4-7): ``F = -k x - b dx/dt`` with ``x = L - l``, ``L = (1 + side * sigma * z) L(0)`` and
``z = 2 s - 1``; it pushes when compressed. ``MUSCLE_VISCOELASTIC`` (eqs 8-10): ``F = u - k u x - b u dx/dt`` with
``u = U s``, clamped at 0 (it never pushes) and, with a tension limit ``c > 0``, at ``c u``. Where the command
changed since ``command_prev`` the pull is the mean of the tensions under both (NaN before: half the tension).
:func:`eval_drive_targets` maps a command ``s`` in [0, 1] onto a driven hinge's limits. The models in full:
``docs/design/muscles.md``.
"""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})

MUSCLE_SPRING = wp.constant(0)
MUSCLE_VISCOELASTIC = wp.constant(1)


@wp.func
def point_state(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    body: int,
    local: wp.vec3,
):
    """World position, world velocity and lever arm from the centre of mass of a point fixed on a body."""
    X = body_q[body]
    p = wp.transform_point(X, local)
    r = p - wp.transform_point(X, body_com[body])
    qd = body_qd[body]
    v = wp.spatial_bottom(qd) + wp.cross(wp.spatial_top(qd), r)
    return p, v, r


@wp.func
def muscle_tension(
    kind: int,
    length: float,
    velocity: float,
    rest_length: float,
    stiffness: float,
    damping: float,
    sigma: float,
    side: float,
    max_force: float,
    tension_limit: float,
    s: float,
):
    """Tension (N, positive pulls) of one muscle of current ``length`` and lengthening rate ``velocity``."""
    tension = float(0.0)
    if kind == MUSCLE_SPRING:
        z = 2.0 * s - 1.0
        natural = (1.0 + side * sigma * z) * rest_length
        x = natural - length
        tension = -stiffness * x + damping * velocity  # dx/dt = -dl/dt
    else:
        u = max_force * wp.clamp(s, 0.0, 1.0)
        x = rest_length - length
        tension = wp.max(u - stiffness * u * x + damping * u * velocity, 0.0)
        if tension_limit > 0.0:
            tension = wp.min(tension, tension_limit * u)
    return tension


@wp.func
def eval_muscle(
    tid: int,
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    muscle_kind: wp.array(dtype=wp.int32),
    muscle_point_start: wp.array(dtype=wp.int32),
    muscle_point_count: wp.array(dtype=wp.int32),
    point_body: wp.array(dtype=wp.int32),
    point_local: wp.array(dtype=wp.vec3),
    muscle_rest_length: wp.array(dtype=float),
    muscle_stiffness: wp.array(dtype=float),
    muscle_damping: wp.array(dtype=float),
    muscle_sigma: wp.array(dtype=float),
    muscle_side: wp.array(dtype=float),
    muscle_max_force: wp.array(dtype=float),
    muscle_tension_limit: wp.array(dtype=float),
    muscle_command_index: wp.array(dtype=wp.int32),
    command: wp.array(dtype=float),
    command_prev: wp.array(dtype=float),
    # outputs
    muscle_length: wp.array(dtype=float),
    muscle_velocity: wp.array(dtype=float),
    muscle_force: wp.array(dtype=float),
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """Muscle ``tid``: its length, lengthening rate and tension, and its pull added to ``body_f`` (by the thread
    that owns the muscle's copy)."""
    start = muscle_point_start[tid]
    count = muscle_point_count[tid]

    # path length and its rate of change
    length = float(0.0)
    velocity = float(0.0)
    p0, v0, r0 = point_state(body_q, body_qd, body_com, point_body[start], point_local[start])
    for i in range(1, count):
        p1, v1, r1 = point_state(body_q, body_qd, body_com, point_body[start + i], point_local[start + i])
        d = p1 - p0
        seg = wp.length(d)
        length += seg
        if seg > 0.0:
            velocity += wp.dot(d / seg, v1 - v0)
        p0 = p1
        v0 = v1

    # across a command's jump the kick takes the mean of the tensions under the previous command and this one
    # (a NaN before stands for no pull: half of this one's)
    s_now = command[muscle_command_index[tid]]
    s_prev = command_prev[muscle_command_index[tid]]
    kicks = int(1)
    if s_prev != s_now:  # also where s_prev is NaN
        kicks = 2
    tension = float(0.0)
    for k in range(kicks):
        s = s_now  # a NaN command gives a NaN pull (the copy then fails), a NaN before gives none
        if k == 1:
            s = s_prev
        if k == 0 or not wp.isnan(s):
            tension = tension + muscle_tension(
                muscle_kind[tid],
                length,
                velocity,
                muscle_rest_length[tid],
                muscle_stiffness[tid],
                muscle_damping[tid],
                muscle_sigma[tid],
                muscle_side[tid],
                muscle_max_force[tid],
                muscle_tension_limit[tid],
                s,
            )
    if kicks == 2:
        tension = 0.5 * tension
    muscle_length[tid] = length
    muscle_velocity[tid] = velocity
    muscle_force[tid] = tension

    # each segment pulls its two ends toward each other
    b0 = point_body[start]
    p0, v0, r0 = point_state(body_q, body_qd, body_com, b0, point_local[start])
    for i in range(1, count):
        b1 = point_body[start + i]
        p1, v1, r1 = point_state(body_q, body_qd, body_com, b1, point_local[start + i])
        d = p1 - p0
        seg = wp.length(d)
        if seg > 0.0:
            f = tension / seg * d  # on the first end, toward the second
            body_f[b0] = body_f[b0] + wp.spatial_vector(wp.cross(r0, f), f)
            body_f[b1] = body_f[b1] + wp.spatial_vector(wp.cross(r1, -f), -f)
        b0 = b1
        p0 = p1
        r0 = r1


def _muscles_kernel(masked: bool = False, module=None):
    """``eval_muscles``; with ``masked`` thread ``c`` evaluates copy ``copy_list[c]`` (-1: none;
    ``kernels/impacts.py`` builds that one, in its ``module``: this one ignores ``copy_list``)."""

    def eval_muscles(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_com: wp.array(dtype=wp.vec3),
        muscle_kind: wp.array(dtype=wp.int32),
        muscle_point_start: wp.array(dtype=wp.int32),
        muscle_point_count: wp.array(dtype=wp.int32),
        point_body: wp.array(dtype=wp.int32),
        point_local: wp.array(dtype=wp.vec3),
        muscle_rest_length: wp.array(dtype=float),
        muscle_stiffness: wp.array(dtype=float),
        muscle_damping: wp.array(dtype=float),
        muscle_sigma: wp.array(dtype=float),
        muscle_side: wp.array(dtype=float),
        muscle_max_force: wp.array(dtype=float),
        muscle_tension_limit: wp.array(dtype=float),
        muscle_command_index: wp.array(dtype=wp.int32),
        command: wp.array(dtype=float),
        command_prev: wp.array(dtype=float),
        muscles_per_copy: int,
        copy_list: wp.array(dtype=wp.int32),
        # outputs
        muscle_length: wp.array(dtype=float),
        muscle_velocity: wp.array(dtype=float),
        muscle_force: wp.array(dtype=float),
        body_f: wp.array(dtype=wp.spatial_vector),
    ):
        """One thread per copy: its muscles in order (``eval_muscle``), so each body's sum has a fixed order."""
        c = wp.tid()
        if wp.static(masked):  # thread c: the c-th listed copy
            c = copy_list[c]
            if c < 0:
                return
        for k in range(muscles_per_copy):
            eval_muscle(
                c * muscles_per_copy + k,
                body_q,
                body_qd,
                body_com,
                muscle_kind,
                muscle_point_start,
                muscle_point_count,
                point_body,
                point_local,
                muscle_rest_length,
                muscle_stiffness,
                muscle_damping,
                muscle_sigma,
                muscle_side,
                muscle_max_force,
                muscle_tension_limit,
                muscle_command_index,
                command,
                command_prev,
                muscle_length,
                muscle_velocity,
                muscle_force,
                body_f,
            )

    return wp.Kernel(eval_muscles, key="eval_muscles" + ("_masked" if masked else ""), module=module)


eval_muscles = _muscles_kernel()


@wp.kernel
def eval_drive_targets(
    command: wp.array(dtype=float),
    drive_command_index: wp.array(dtype=wp.int32),
    drive_lower: wp.array(dtype=float),
    drive_upper: wp.array(dtype=float),
    drive_hinge: wp.array(dtype=wp.int32),
    # outputs
    hinge_target: wp.array(dtype=float),
):
    """Target angle of each directly driven hinge: the command ``s`` in [0, 1] spans the hinge's limits."""
    tid = wp.tid()
    s = wp.clamp(command[drive_command_index[tid]], 0.0, 1.0)
    hinge_target[drive_hinge[tid]] = drive_lower[tid] + s * (drive_upper[tid] - drive_lower[tid])


@wp.kernel
def store_controls(
    command: wp.array(dtype=float),
    hinge_target: wp.array(dtype=float),
    # outputs
    command_prev: wp.array(dtype=float),
    hinge_target_prev: wp.array(dtype=float),
):
    """After a step: the commands and hinge targets it kicked with become the previous ones (the next step kicks
    with them as they are unless the controller changes them)."""
    i = wp.tid()
    if i < command.shape[0]:
        command_prev[i] = command[i]
    if i < hinge_target.shape[0]:
        hinge_target_prev[i] = hinge_target[i]
