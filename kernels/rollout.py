"""Per-copy bookkeeping of an episode: the tracked point, the distance to the light, fitness, failure and freezing."""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.kernel
def eval_tracking(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    body_mass: wp.array(dtype=float),
    bodies_per_copy: int,
    track_body: int,
    light: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.vec3),
    max_distance: float,
    max_speed: float,
    accumulate: int,
    # outputs
    failed: wp.array(dtype=wp.int32),
    position: wp.array(dtype=wp.vec3),
    distance: wp.array(dtype=float),
    fitness: wp.array(dtype=float),
):
    """Copy ``n``: tracked point (its centre of mass, or the centre of mass of ``track_body``), ``D = |light - p|``,
    ``fitness += D`` (when ``accumulate``); a copy whose state is NaN or leaves the sane range fails for good."""
    n = wp.tid()
    if failed[n] != 0:
        return
    p = wp.vec3(0.0)
    m = float(0.0)
    sane = int(1)
    for k in range(bodies_per_copy):
        b = n * bodies_per_copy + k
        x = wp.transform_point(body_q[b], body_com[b])
        if track_body < 0 or k == track_body:
            p += body_mass[b] * x
            m += body_mass[b]
        qd = body_qd[b]
        speed = wp.length(wp.spatial_bottom(qd)) + 0.01 * wp.length(wp.spatial_top(qd))
        if not (speed < max_speed) or not (wp.length(x - start[n]) < max_distance):  # NaN fails both
            sane = 0
    if sane == 0:
        failed[n] = 1
        return
    p = p / m
    d = wp.length(light[n] - p)
    position[n] = p
    distance[n] = d
    if accumulate != 0:
        fitness[n] += d


@wp.kernel
def freeze_failed(
    failed: wp.array(dtype=wp.int32),
    bodies_per_copy: int,
    rest_q: wp.array(dtype=wp.transform),
    # outputs
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
):
    """Holds the bodies of failed copies at their rest pose, at rest, so their numbers stay finite."""
    b = wp.tid()
    if failed[b / bodies_per_copy] != 0:
        body_q[b] = rest_q[b]
        body_qd[b] = wp.spatial_vector()
