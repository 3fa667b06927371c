"""Water forces per mesh triangle: quadratic drag (paper eq. 3) and hydrostatic pressure (buoyancy).

Everything is evaluated in the body frame relative to the centre of mass and rotated to world once per triangle.
The wrench written to ``body_f`` is (torque about the centre of mass, force), world frame: the convention of
warp.sim's maximal-coordinate integrators (XPBD, semi-implicit), see ``warp_animats.sim``.
"""

import warp as wp


@wp.func
def drag_force(
    rel_vel: wp.vec3,
    normal: wp.vec3,
    area: float,
    rho: float,
    c_w: float,
    c_lin: float,
    c_skin: float,
):
    """Force on one triangle moving with ``rel_vel`` relative to the water (all in one frame).

    Quadratic pressure drag ``-1/2 rho C_w s u_n^2 n`` on faces that lead into the flow (``u_n > 0``), an optional
    linear term ``-c_lin s u_n n`` on the same faces, and optional skin friction ``-1/2 rho C_f s |u_t| u_t``.
    """
    u_n = wp.dot(rel_vel, normal)
    f = wp.vec3(0.0)
    if u_n > 0.0:
        f = -(0.5 * rho * c_w * u_n + c_lin) * area * u_n * normal
    if c_skin > 0.0:
        u_t = rel_vel - u_n * normal
        f = f - 0.5 * rho * c_skin * area * wp.length(u_t) * u_t
    return f


@wp.func
def pressure_on_triangle(
    q0: wp.vec3,
    q1: wp.vec3,
    q2: wp.vec3,
    e0: float,
    e1: float,
    e2: float,
    rho_g: float,
):
    """Hydrostatic force and moment (about the frame origin) of pressure ``rho g e`` on a triangle.

    ``e`` (depth) is linear over the triangle, so the force ``-int p n dA`` is exact with the mean depth and the
    moment ``-int p r x n dA`` is exact with the edge-midpoint rule (exact for quadratics).

    Returns:
        A spatial vector (moment, force).
    """
    a_vec = 0.5 * wp.cross(q1 - q0, q2 - q0)  # area times outward normal
    force = -rho_g * (e0 + e1 + e2) / 3.0 * a_vec
    m01 = 0.5 * (q0 + q1)
    m12 = 0.5 * (q1 + q2)
    m20 = 0.5 * (q2 + q0)
    s = (0.5 * (e0 + e1)) * m01 + (0.5 * (e1 + e2)) * m12 + (0.5 * (e2 + e0)) * m20
    moment = -rho_g / 3.0 * wp.cross(s, a_vec)
    return wp.spatial_vector(moment, force)


@wp.func
def edge_cut(a: wp.vec3, b: wp.vec3, ea: float, eb: float):
    """The point where depth crosses zero on the edge from ``a`` (depth ``ea``) to ``b`` (depth ``eb``)."""
    return a + (b - a) * (ea / (ea - eb))


@wp.func
def submerged_pressure(
    v0: wp.vec3,
    v1: wp.vec3,
    v2: wp.vec3,
    e0: float,
    e1: float,
    e2: float,
    rho_g: float,
):
    """Pressure wrench on the submerged part (depth >= 0) of a triangle, and the submerged area fraction.

    The triangle is clipped at the water surface: a corner triangle when one corner is under water, a quad (two
    triangles) when two are.

    Returns:
        (spatial vector (moment about the frame origin, force), submerged fraction of the area in [0, 1]).
    """
    w = wp.spatial_vector()
    frac = float(0.0)
    n_wet = int(0)
    if e0 >= 0.0:
        n_wet += 1
    if e1 >= 0.0:
        n_wet += 1
    if e2 >= 0.0:
        n_wet += 1
    if n_wet == 3:
        w = pressure_on_triangle(v0, v1, v2, e0, e1, e2, rho_g)
        frac = 1.0
    elif n_wet > 0:
        # rotate the corners so that the odd one out comes first: a = lone wet (n_wet == 1) or lone dry corner
        a = v0
        b = v1
        c = v2
        ea = e0
        eb = e1
        ec = e2
        lone_wet = n_wet == 1
        if (e1 >= 0.0) == lone_wet:
            a = v1
            b = v2
            c = v0
            ea = e1
            eb = e2
            ec = e0
        elif (e2 >= 0.0) == lone_wet:
            a = v2
            b = v0
            c = v1
            ea = e2
            eb = e0
            ec = e1
        pab = edge_cut(a, b, ea, eb)
        pac = edge_cut(a, c, ea, ec)
        full = wp.length(wp.cross(b - a, c - a))
        if lone_wet:
            w = pressure_on_triangle(a, pab, pac, ea, 0.0, 0.0, rho_g)
            part = wp.length(wp.cross(pab - a, pac - a))
            frac = part / full
        else:
            # wet quad b, c, pac, pab keeps the winding of (a, b, c)
            w = pressure_on_triangle(b, c, pac, eb, ec, 0.0, rho_g)
            w = w + pressure_on_triangle(b, pac, pab, eb, 0.0, 0.0, rho_g)
            dry = wp.length(wp.cross(pab - a, pac - a))
            frac = 1.0 - dry / full
    return w, frac


@wp.kernel
def eval_water_bodies(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    body_radius: wp.array(dtype=float),
    up: wp.vec3,
    current: wp.vec3,
    surface_height: float,
    has_surface: int,
    buoyancy_mode: int,
    # outputs
    body_omega_b: wp.array(dtype=wp.vec3),
    body_vel_b: wp.array(dtype=wp.vec3),
    body_up_b: wp.array(dtype=wp.vec3),
    body_depth: wp.array(dtype=wp.vec2),
    body_wrench: wp.array(dtype=wp.spatial_vector),
):
    """Per body, once per step: the body-frame quantities every triangle of the body needs.

    Body frame: angular velocity, velocity of the centre of mass relative to the water, up direction.
    ``body_depth[b]``: (depth of the centre of mass, 1 if the triangles must integrate pressure).
    A body whose bounding sphere is under water (or with no surface) gets its buoyancy in closed form later: over a
    closed mesh the exact per-triangle integral is ``rho V g`` up through the centroid of volume.
    """
    b = wp.tid()
    X = body_q[b]
    rot = wp.transform_get_rotation(X)
    qd = body_qd[b]
    body_omega_b[b] = wp.quat_rotate_inv(rot, wp.spatial_top(qd))
    body_vel_b[b] = wp.quat_rotate_inv(rot, wp.spatial_bottom(qd) - current)
    body_up_b[b] = wp.quat_rotate_inv(rot, up)
    e_com = float(0.0)
    per_triangle = float(0.0)
    if has_surface != 0:
        e_com = surface_height - wp.dot(up, wp.transform_point(X, body_com[b]))
        if e_com < body_radius[b]:
            per_triangle = 1.0
    if buoyancy_mode == 2:
        per_triangle = 1.0
    body_depth[b] = wp.vec2(e_com, per_triangle)
    body_wrench[b] = wp.spatial_vector()


@wp.kernel
def eval_water_triangles(
    body_com: wp.array(dtype=wp.vec3),
    body_omega_b: wp.array(dtype=wp.vec3),
    body_vel_b: wp.array(dtype=wp.vec3),
    body_up_b: wp.array(dtype=wp.vec3),
    body_depth: wp.array(dtype=wp.vec2),
    tri_body: wp.array(dtype=wp.int32),
    tri_vertex: wp.array(dtype=wp.vec3, ndim=2),
    tri_centroid: wp.array(dtype=wp.vec3),
    tri_normal: wp.array(dtype=wp.vec3),
    tri_area: wp.array(dtype=float),
    rho: float,
    gravity: float,
    c_w: float,
    c_lin: float,
    c_skin: float,
    has_surface: int,
    buoyancy_mode: int,
    # outputs
    body_wrench: wp.array(dtype=wp.spatial_vector),
):
    """Per triangle: drag at its centroid and (where needed) the exact pressure, summed per body in its frame."""
    tid = wp.tid()
    b = tri_body[tid]
    com = body_com[b]
    depth = body_depth[b]

    w = wp.spatial_vector()
    wet = float(1.0)
    if buoyancy_mode != 0 and depth[1] > 0.0:
        up_b = body_up_b[b]
        v0 = tri_vertex[tid, 0] - com
        v1 = tri_vertex[tid, 1] - com
        v2 = tri_vertex[tid, 2] - com
        # depth below the surface; without one, relative to the centre of mass (the constant part of the pressure
        # integrates to zero over a closed mesh, and keeping it small keeps float32 exact)
        e0 = depth[0] - wp.dot(up_b, v0)
        e1 = depth[0] - wp.dot(up_b, v1)
        e2 = depth[0] - wp.dot(up_b, v2)
        if has_surface != 0:
            w, wet = submerged_pressure(v0, v1, v2, e0, e1, e2, rho * gravity)
        else:
            w = pressure_on_triangle(v0, v1, v2, e0, e1, e2, rho * gravity)
    elif has_surface != 0 and depth[1] > 0.0:
        # near the surface without pressure: still only the wet part feels drag
        up_b = body_up_b[b]
        e0 = depth[0] - wp.dot(up_b, tri_vertex[tid, 0] - com)
        e1 = depth[0] - wp.dot(up_b, tri_vertex[tid, 1] - com)
        e2 = depth[0] - wp.dot(up_b, tri_vertex[tid, 2] - com)
        _w, wet = submerged_pressure(tri_vertex[tid, 0], tri_vertex[tid, 1], tri_vertex[tid, 2], e0, e1, e2, 0.0)

    if wet > 0.0:
        r = tri_centroid[tid] - com
        rel = body_vel_b[b] + wp.cross(body_omega_b[b], r)
        f = drag_force(rel, tri_normal[tid], tri_area[tid] * wet, rho, c_w, c_lin, c_skin)
        w = w + wp.spatial_vector(wp.cross(r, f), f)

    wp.atomic_add(body_wrench, b, w)


@wp.kernel
def apply_water_wrench(
    body_q: wp.array(dtype=wp.transform),
    body_com: wp.array(dtype=wp.vec3),
    body_volume: wp.array(dtype=float),
    body_volume_centroid: wp.array(dtype=wp.vec3),
    body_depth: wp.array(dtype=wp.vec2),
    body_wrench: wp.array(dtype=wp.spatial_vector),
    up: wp.vec3,
    rho: float,
    gravity: float,
    buoyancy_mode: int,
    overwrite: int,
    # outputs
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """Per body: rotates the summed wrench to world, adds closed-form buoyancy where it applies, into ``body_f``
    (``overwrite``: stores instead of adding, which spares clearing ``body_f`` first)."""
    b = wp.tid()
    rot = wp.transform_get_rotation(body_q[b])
    w = body_wrench[b]
    torque = wp.quat_rotate(rot, wp.spatial_top(w))
    force = wp.quat_rotate(rot, wp.spatial_bottom(w))
    if buoyancy_mode != 0 and body_depth[b][1] == 0.0:
        fb = rho * gravity * body_volume[b] * up
        lever = wp.quat_rotate(rot, body_volume_centroid[b] - body_com[b])
        force = force + fb
        torque = torque + wp.cross(lever, fb)
    if overwrite != 0:
        body_f[b] = wp.spatial_vector(torque, force)
    else:
        wp.atomic_add(body_f, b, wp.spatial_vector(torque, force))
