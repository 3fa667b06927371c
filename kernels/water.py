"""Water forces per mesh triangle: quadratic drag (paper eq. 3) and hydrostatic pressure (buoyancy).

One kernel per drag rule (``eval_water_exact``, ``eval_water_centroid``), one thread per body: its triangles'
wrenches summed in triangle order (no atomics, so the result does not depend on the order threads run in, on the CPU
or on CUDA). The per-triangle rules:
``triangle_wrench_centroid`` samples the drag at the centroid (the paper's rule); ``triangle_wrench_exact``
integrates the same law exactly over the triangle's wet, leading part (closed forms, docs/design/water.md).
With the Jacobian, a wholly wet body with the pressure drag alone takes ``water_planar``'s fast path (the same
wrench to rounding). Everything is evaluated in the body frame relative to the centre of mass and rotated to world
once per body. The wrench written to ``body_f`` is (torque about the centre of mass, force), world frame: the
convention of the maximal-coordinate integrators, see ``warp_animats.physics``.
"""

import warp as wp

from .buoyancy import (
    corner_depths,
    lead_count,
    odd_sign_first,
    pressure_on_triangle,
    submerged_pressure,
    wet_pieces,
)
from .listed import listed_body
from .water_implicit import assemble_jacobian, face_blocks, leading_moments
from .water_planar import planar_blocks, planar_moments

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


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
def drag_integral(
    p0: wp.vec3,
    p1: wp.vec3,
    p2: wp.vec3,
    u0: float,
    u1: float,
    u2: float,
    area: float,
    normal: wp.vec3,
    k_quad: float,
    c_lin: float,
):
    """``-int (k_quad u^2 + c_lin u) n dA`` and its moment over a triangle on which ``u`` is linear (closed form):
    with ``S = sum u_i`` and ``Q = sum_{i <= j} u_i u_j``, ``int u dA = a S / 3``, ``int u^2 dA = a Q / 6``,
    ``int r u dA = a / 12 sum (S + u_i) r_i``, ``int r u^2 dA = a / 30 sum (Q + u_i (S + u_i)) r_i``.

    Returns:
        A spatial vector (moment about the frame origin, force).
    """
    s = u0 + u1 + u2
    q = 0.5 * (s * s + u0 * u0 + u1 * u1 + u2 * u2)
    psum = p0 + p1 + p2
    c_uu = k_quad * area * (1.0 / 30.0)
    c_u = c_lin * area * (1.0 / 12.0)
    # k_quad int r u^2 + c_lin int r u, and k_quad int u^2 + c_lin int u
    m = (c_uu * q + c_u * s) * psum
    m = m + (c_uu * u0 * (s + u0) + c_u * u0) * p0
    m = m + (c_uu * u1 * (s + u1) + c_u * u1) * p1
    m = m + (c_uu * u2 * (s + u2) + c_u * u2) * p2
    i = 5.0 * c_uu * q + 4.0 * c_u * s
    return wp.spatial_vector(-wp.cross(m, normal), -i * normal)


@wp.func
def corner_integral(
    pk: wp.vec3,
    pj: wp.vec3,
    pl: wp.vec3,
    uk: float,
    uj: float,
    ul: float,
    area: float,
    normal: wp.vec3,
    k_quad: float,
    c_lin: float,
):
    """``drag_integral`` over the corner at ``pk`` cut off by ``u = 0`` (``uk`` of the other sign than ``uj`` and
    ``ul``): the triangle ``pk``, ``pk + t_j (pj - pk)``, ``pk + t_l (pl - pk)`` with ``t = uk / (uk - u)``, on which
    ``u`` is ``uk`` at ``pk`` and 0 at the cuts."""
    t_j = uk / (uk - uj)
    t_l = uk / (uk - ul)
    a = area * t_j * t_l
    # drag_integral with u = (uk, 0, 0): S = uk, Q = uk^2
    c_uu = k_quad * a * uk * uk * (1.0 / 30.0)
    c_u = c_lin * a * uk * (1.0 / 12.0)
    cuts = (2.0 * pk + t_j * (pj - pk)) + t_l * (pl - pk)
    m = (c_uu + c_u) * cuts + (3.0 * c_uu + 2.0 * c_u) * pk
    i = 5.0 * c_uu + 4.0 * c_u
    return wp.spatial_vector(-wp.cross(m, normal), -i * normal)


@wp.func
def leading_drag(
    p0: wp.vec3,
    p1: wp.vec3,
    p2: wp.vec3,
    u0: float,
    u1: float,
    u2: float,
    area: float,
    normal: wp.vec3,
    k_quad: float,
    c_lin: float,
):
    """Exact pressure drag (quadratic and linear) on the leading part (``u > 0``) of a flat triangle of a rigid
    body, whose normal velocity ``u`` is linear with corner values ``u_i``: the whole triangle, a corner (one corner
    leads) or the whole triangle less a corner (one trails; the integrands are polynomials, so the integral over
    the quad is the difference). Selects instead of branches where the signs are mixed (a swim's common case).

    Returns:
        A spatial vector (moment about the frame origin, force).
    """
    n_lead = lead_count(u0, u1, u2)
    w = wp.spatial_vector()
    if n_lead > 0:
        w = drag_integral(p0, p1, p2, u0, u1, u2, area, normal, k_quad, c_lin)
    if n_lead > 0 and n_lead < 3:
        lone = n_lead == 1
        pk, pj, pl, uk, uj, ul = odd_sign_first(p0, p1, p2, u0, u1, u2, lone)
        c = corner_integral(pk, pj, pl, uk, uj, ul, area, normal, k_quad, c_lin)
        w = wp.where(lone, c, w - c)
    return w


@wp.func
def skin_point(r: wp.vec3, weight: float, vel: wp.vec3, omega: wp.vec3, normal: wp.vec3, k_skin: float):
    """One quadrature point of skin friction ``-k_skin |u_t| u_t`` of weight ``weight`` (m^2): (moment, force)."""
    rel = vel + wp.cross(omega, r)
    u_t = rel - wp.dot(rel, normal) * normal
    f = -(k_skin * weight * wp.length(u_t)) * u_t
    return wp.spatial_vector(wp.cross(r, f), f)


@wp.func
def skin_friction(
    p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, area: float, vel: wp.vec3, omega: wp.vec3, normal: wp.vec3, k_skin: float
):
    """Skin friction over a triangle with the 6-point degree-4 rule (Dunavant): exact when ``u_t`` keeps its
    direction over the triangle (``|u_t| u_t`` is then quadratic, its moment cubic), else of local order 5."""
    wa = 0.223381589678011 * area
    wb = 0.109951743655322 * area
    la = 0.445948490915965
    lb = 0.091576213509771
    w = skin_point(la * (p0 + p1) + (1.0 - 2.0 * la) * p2, wa, vel, omega, normal, k_skin)
    w = w + skin_point(la * (p1 + p2) + (1.0 - 2.0 * la) * p0, wa, vel, omega, normal, k_skin)
    w = w + skin_point(la * (p2 + p0) + (1.0 - 2.0 * la) * p1, wa, vel, omega, normal, k_skin)
    w = w + skin_point(lb * (p0 + p1) + (1.0 - 2.0 * lb) * p2, wb, vel, omega, normal, k_skin)
    w = w + skin_point(lb * (p1 + p2) + (1.0 - 2.0 * lb) * p0, wb, vel, omega, normal, k_skin)
    w = w + skin_point(lb * (p2 + p0) + (1.0 - 2.0 * lb) * p1, wb, vel, omega, normal, k_skin)
    return w


@wp.func
def wet_piece_drag(
    p0: wp.vec3,
    p1: wp.vec3,
    p2: wp.vec3,
    area: float,
    vel: wp.vec3,
    omega: wp.vec3,
    normal: wp.vec3,
    k_quad: float,
    c_lin: float,
    k_skin: float,
):
    """Exact pressure drag, and skin friction where it is on, of one wholly wet triangle: (moment, force).

    The normal velocity ``u(r) = n . (v + omega x r) = n . v + (n x omega) . r`` is linear over the triangle.
    """
    u_lin = wp.dot(normal, vel)
    g = wp.cross(normal, omega)
    u0 = u_lin + wp.dot(g, p0)
    u1 = u_lin + wp.dot(g, p1)
    u2 = u_lin + wp.dot(g, p2)
    w = leading_drag(p0, p1, p2, u0, u1, u2, area, normal, k_quad, c_lin)
    if k_skin > 0.0:
        w = w + skin_friction(p0, p1, p2, area, vel, omega, normal, k_skin)
    return w


@wp.func
def exact_drag(
    v0: wp.vec3,
    v1: wp.vec3,
    v2: wp.vec3,
    e0: float,
    e1: float,
    e2: float,
    area: float,
    vel: wp.vec3,
    omega: wp.vec3,
    normal: wp.vec3,
    k_quad: float,
    c_lin: float,
    k_skin: float,
):
    """Drag integrated over the part of a triangle that is under water (depth ``e >= 0``) and leading
    (``u_n > 0``): the wet part is clipped as in ``submerged_pressure``, each wet piece by ``wet_piece_drag``.

    Returns:
        A spatial vector (moment about the frame origin, force).
    """
    w = wp.spatial_vector()
    n, a0, b0, c0, s0, a1, b1, c1, s1 = wet_pieces(v0, v1, v2, e0, e1, e2, area)
    if n > 0:
        w = wet_piece_drag(a0, b0, c0, s0, vel, omega, normal, k_quad, c_lin, k_skin)
    if n > 1:
        w = w + wet_piece_drag(a1, b1, c1, s1, vel, omega, normal, k_quad, c_lin, k_skin)
    return w


@wp.func
def wet_piece_moments(
    p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, area: float, vel: wp.vec3, omega: wp.vec3, normal: wp.vec3,
    k_quad: float, c_lin: float,
):
    """``water_implicit.leading_moments`` of one wholly wet triangle over its corners crossed with the normal
    (``n x p_i``, as ``water_implicit.face_blocks`` reads them): the Jacobian of ``wet_piece_drag``'s pressure drag
    (skin friction stays explicit)."""
    u_lin = wp.dot(normal, vel)
    g = wp.cross(normal, omega)
    return leading_moments(
        wp.cross(normal, p0), wp.cross(normal, p1), wp.cross(normal, p2),
        u_lin + wp.dot(g, p0), u_lin + wp.dot(g, p1), u_lin + wp.dot(g, p2), area, k_quad, c_lin,
    )


@wp.func
def drag_moments_exact(
    v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, normal: wp.vec3, area: float, vel: wp.vec3, omega: wp.vec3,
    up_b: wp.vec3, depth: wp.vec2, k_quad: float, c_lin: float, has_surface: int,
):
    """The moments of the drag Jacobian's weight over the part of a triangle ``triangle_wrench_exact`` drags: its
    wet (clipped as in ``exact_drag``) and leading part."""
    a0 = float(0.0)
    a1 = wp.vec3(0.0)
    a2 = wp.mat33(0.0)
    if has_surface != 0 and depth[1] > 0.0:
        e0, e1, e2 = corner_depths(depth[0], up_b, v0, v1, v2)
        n, p0, q0, r0, s0, p1, q1, r1, s1 = wet_pieces(v0, v1, v2, e0, e1, e2, area)
        if n > 0:
            a0, a1, a2 = wet_piece_moments(p0, q0, r0, s0, vel, omega, normal, k_quad, c_lin)
        if n > 1:
            b0, b1, b2 = wet_piece_moments(p1, q1, r1, s1, vel, omega, normal, k_quad, c_lin)
            a0 = a0 + b0
            a1 = a1 + b1
            a2 = a2 + b2
    else:
        a0, a1, a2 = wet_piece_moments(v0, v1, v2, area, vel, omega, normal, k_quad, c_lin)
    return a0, a1, a2


@wp.func
def drag_moments_centroid(
    v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, centroid: wp.vec3, normal: wp.vec3, area: float, vel: wp.vec3,
    omega: wp.vec3, up_b: wp.vec3, depth: wp.vec2, k_quad: float, c_lin: float, has_surface: int,
):
    """The same for ``triangle_wrench_centroid``: its one sample, weight ``(2 k u + c) s`` at the centroid where it
    leads (``s``: the wet area), the centroid crossed with the normal as ``wet_piece_moments``."""
    wet = float(1.0)
    if has_surface != 0 and depth[1] > 0.0:
        e0, e1, e2 = corner_depths(depth[0], up_b, v0, v1, v2)
        _w, wet = submerged_pressure(v0, v1, v2, e0, e1, e2, 0.0)
    u = wp.dot(vel + wp.cross(omega, centroid), normal)
    a0 = float(0.0)
    if u > 0.0 and wet > 0.0:
        a0 = (2.0 * k_quad * u + c_lin) * area * wet
    nc = wp.cross(normal, centroid)
    return a0, a0 * nc, a0 * wp.outer(nc, nc)


@wp.func
def triangle_wrench_centroid(
    v0: wp.vec3,
    v1: wp.vec3,
    v2: wp.vec3,
    centroid: wp.vec3,
    normal: wp.vec3,
    area: float,
    vel: wp.vec3,
    omega: wp.vec3,
    up_b: wp.vec3,
    depth: wp.vec2,
    rho: float,
    gravity: float,
    c_w: float,
    c_lin: float,
    c_skin: float,
    has_surface: int,
    buoyancy_mode: int,
):
    """One triangle's drag at its centroid (the paper's rule) and, where needed, its exact pressure: (moment about
    the centre of mass, force), body frame. Corners and centroid relative to the centre of mass."""
    w = wp.spatial_vector()
    wet = float(1.0)
    if buoyancy_mode != 0 and depth[1] > 0.0:
        # depth below the surface; without one, relative to the centre of mass (the constant part of the pressure
        # integrates to zero over a closed mesh, and keeping it small keeps float32 exact)
        e0, e1, e2 = corner_depths(depth[0], up_b, v0, v1, v2)
        if has_surface != 0:
            w, wet = submerged_pressure(v0, v1, v2, e0, e1, e2, rho * gravity)
        else:
            w = pressure_on_triangle(v0, v1, v2, e0, e1, e2, rho * gravity)
    elif has_surface != 0 and depth[1] > 0.0:
        # near the surface without pressure: still only the wet part feels drag
        e0, e1, e2 = corner_depths(depth[0], up_b, v0, v1, v2)
        _w, wet = submerged_pressure(v0, v1, v2, e0, e1, e2, 0.0)
    if wet > 0.0:
        rel = vel + wp.cross(omega, centroid)
        f = drag_force(rel, normal, area * wet, rho, c_w, c_lin, c_skin)
        w = w + wp.spatial_vector(wp.cross(centroid, f), f)
    return w


@wp.func
def triangle_wrench_exact(
    v0: wp.vec3,
    v1: wp.vec3,
    v2: wp.vec3,
    normal: wp.vec3,
    area: float,
    vel: wp.vec3,
    omega: wp.vec3,
    up_b: wp.vec3,
    depth: wp.vec2,
    rho: float,
    gravity: float,
    c_w: float,
    c_lin: float,
    c_skin: float,
    has_surface: int,
    buoyancy_mode: int,
):
    """One triangle's drag integrated exactly over its wet, leading part and, where needed, its exact pressure:
    (moment about the centre of mass, force), body frame. Corners relative to the centre of mass."""
    k_quad = 0.5 * rho * c_w
    k_skin = 0.5 * rho * c_skin
    w = wp.spatial_vector()
    if depth[1] > 0.0 and (has_surface != 0 or buoyancy_mode != 0):
        # depth below the surface; without one, relative to the centre of mass (as in the centroid rule)
        e0, e1, e2 = corner_depths(depth[0], up_b, v0, v1, v2)
        if has_surface != 0:
            if buoyancy_mode != 0:
                w, _wet = submerged_pressure(v0, v1, v2, e0, e1, e2, rho * gravity)
            w = w + exact_drag(v0, v1, v2, e0, e1, e2, area, vel, omega, normal, k_quad, c_lin, k_skin)
        else:
            w = pressure_on_triangle(v0, v1, v2, e0, e1, e2, rho * gravity)
    if has_surface == 0 or depth[1] == 0.0:
        # wholly wet: wet_piece_drag, inlined
        u_lin = wp.dot(normal, vel)
        g = wp.cross(normal, omega)
        u0 = u_lin + wp.dot(g, v0)
        u1 = u_lin + wp.dot(g, v1)
        u2 = u_lin + wp.dot(g, v2)
        if u0 > 0.0 or u1 > 0.0 or u2 > 0.0:
            w = w + leading_drag(v0, v1, v2, u0, u1, u2, area, normal, k_quad, c_lin)
        if c_skin > 0.0:
            w = w + skin_friction(v0, v1, v2, area, vel, omega, normal, k_skin)
    return w


def _water_kernel(exact: bool, jacobian: bool, planar_only: bool = False, masked: bool = False, module=None):
    """``eval_water`` with its drag rule fixed when it compiles (``exact``: ``triangle_wrench_exact``) and, with
    ``jacobian``, each body's drag Jacobian (body frame) written to ``body_drag_jac`` (unread without). With
    ``planar_only`` (exact, with the Jacobian) every body takes the fast path and the general one is not compiled:
    for a launch where the fast path's conditions hold for every body whatever its pose (no surface, no
    per-triangle pressure, no linear drag or skin friction; ``water.eval_water`` picks it), the same results bit
    for bit in a smaller function. With ``masked`` thread ``b`` evaluates body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; ``kernels/impacts.py`` builds those, in its ``module``: the others ignore
    ``copy_list``)."""

    def eval_water(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_com: wp.array(dtype=wp.vec3),
        body_radius: wp.array(dtype=float),
        body_volume: wp.array(dtype=float),
        body_volume_centroid: wp.array(dtype=wp.vec3),
        body_tri_start: wp.array(dtype=wp.int32),
        tri_vertex: wp.array(dtype=wp.vec3, ndim=2),
        tri_centroid: wp.array(dtype=wp.vec3),
        tri_normal: wp.array(dtype=wp.vec3),
        tri_area: wp.array(dtype=float),
        plane_start: wp.array(dtype=wp.int32),
        plane_end: wp.array(dtype=wp.int32),
        plane_tri_start: wp.array(dtype=wp.int32),
        plane_normal: wp.array(dtype=wp.vec3),
        plane_t1: wp.array(dtype=wp.vec3),
        plane_t2: wp.array(dtype=wp.vec3),
        plane_corner: wp.array(dtype=wp.vec2, ndim=2),
        plane_area: wp.array(dtype=float),
        up: wp.vec3,
        current: wp.vec3,
        surface_height: float,
        has_surface: int,
        buoyancy_mode: int,
        rho: float,
        gravity: float,
        c_w: float,
        c_lin: float,
        c_skin: float,
        overwrite: int,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_f: wp.array(dtype=wp.spatial_vector),
        body_drag_jac: wp.array(dtype=wp.spatial_matrix),
    ):
        """Per body: the water wrench of its triangles (``body_tri_start[b]`` to ``body_tri_start[b + 1]``),
        summed in triangle order in the body frame, rotated to world, with the closed-form buoyancy where it
        applies, into ``body_f`` (``overwrite``: stored instead of added). The thread owns its body: no atomics, a
        fixed order. A body whose bounding sphere is under water (or with no surface) gets its buoyancy in closed
        form: over a closed mesh the exact per-triangle integral is ``rho V g`` up through the centroid of volume.
        """
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        X = body_q[b]
        rot = wp.transform_get_rotation(X)
        qd = body_qd[b]
        omega = wp.quat_rotate_inv(rot, wp.spatial_top(qd))
        vel = wp.quat_rotate_inv(rot, wp.spatial_bottom(qd) - current)
        up_b = wp.quat_rotate_inv(rot, up)
        com = body_com[b]
        e_com = float(0.0)
        per_triangle = float(0.0)
        if has_surface != 0:
            e_com = surface_height - wp.dot(up, wp.transform_point(X, com))
            if e_com < body_radius[b]:
                per_triangle = 1.0
        if buoyancy_mode == 2:
            per_triangle = 1.0
        depth = wp.vec2(e_com, per_triangle)

        w = wp.spatial_vector()
        k_quad = 0.5 * rho * c_w
        jac_aa = wp.mat33(0.0)
        jac_al = wp.mat33(0.0)
        jac_ll = wp.mat33(0.0)
        # the fast path (exact rule with its Jacobian, wholly wet, pressure drag alone): moments in each plane of the
        # body's surface, read from one copy's planes (kernels/water_planar.py), and the wrench J xi / 2
        planar = wp.static(planar_only)
        if wp.static(exact and jacobian and not planar_only):
            planar = depth[1] == 0.0 and c_lin == 0.0 and c_skin == 0.0
        if planar:
            for p in range(plane_start[b], plane_end[b]):
                n = plane_normal[p]
                t1 = plane_t1[p]
                t2 = plane_t2[p]
                cn = wp.cross(n, com)
                dc = wp.vec2(wp.dot(cn, t1), wp.dot(cn, t2))
                u_n = wp.dot(n, vel)
                om = wp.vec2(wp.dot(omega, t1), wp.dot(omega, t2))
                m0 = float(0.0)
                m1 = wp.vec2(0.0)
                m2 = wp.vec3(0.0)
                for t in range(plane_tri_start[p], plane_tri_start[p + 1]):
                    c0 = plane_corner[t, 0] - dc
                    c1 = plane_corner[t, 1] - dc
                    c2 = plane_corner[t, 2] - dc
                    u0 = u_n - wp.dot(om, c0)
                    u1 = u_n - wp.dot(om, c1)
                    u2 = u_n - wp.dot(om, c2)
                    if u0 > 0.0 or u1 > 0.0 or u2 > 0.0:
                        t0, tv, tm = planar_moments(c0, c1, c2, u0, u1, u2, plane_area[t], 2.0 * k_quad)
                        m0 = m0 + t0
                        m1 = m1 + tv
                        m2 = m2 + tm
                if m0 != 0.0:  # the plane's moments lifted once (a trailing plane adds nothing)
                    b_aa, b_al, b_ll = planar_blocks(m0, m1, m2, t1, t2, n)
                    jac_aa = jac_aa + b_aa
                    jac_al = jac_al + b_al
                    jac_ll = jac_ll + b_ll
            # J = -[[aa, al], [al^T, ll]] and F = J xi / 2 (the drag is homogeneous of degree 2 in the twist)
            w = -0.5 * wp.spatial_vector(
                jac_aa * omega + jac_al * vel, wp.transpose(jac_al) * omega + jac_ll * vel
            )
        if wp.static(not planar_only):  # the general path, not compiled into the planar-only kernel
            for t in range(body_tri_start[b], wp.where(planar, body_tri_start[b], body_tri_start[b + 1])):
                v0 = tri_vertex[t, 0] - com
                v1 = tri_vertex[t, 1] - com
                v2 = tri_vertex[t, 2] - com
                if wp.static(exact):
                    w = w + triangle_wrench_exact(
                        v0, v1, v2, tri_normal[t], tri_area[t], vel, omega, up_b, depth, rho, gravity, c_w, c_lin,
                        c_skin, has_surface, buoyancy_mode,
                    )
                else:
                    w = w + triangle_wrench_centroid(
                        v0, v1, v2, tri_centroid[t] - com, tri_normal[t], tri_area[t], vel, omega, up_b, depth, rho,
                        gravity, c_w, c_lin, c_skin, has_surface, buoyancy_mode,
                    )
                if wp.static(jacobian):
                    if wp.static(exact):
                        a0, a1, a2 = drag_moments_exact(
                            v0, v1, v2, tri_normal[t], tri_area[t], vel, omega, up_b, depth, k_quad, c_lin, has_surface
                        )
                    else:
                        a0, a1, a2 = drag_moments_centroid(
                            v0, v1, v2, tri_centroid[t] - com, tri_normal[t], tri_area[t], vel, omega, up_b, depth,
                            k_quad, c_lin, has_surface,
                        )
                    if a0 != 0.0:
                        b_aa, b_al, b_ll = face_blocks(a0, a1, a2, tri_normal[t])
                        jac_aa = jac_aa + b_aa
                        jac_al = jac_al + b_al
                        jac_ll = jac_ll + b_ll
        if wp.static(jacobian):
            body_drag_jac[b] = assemble_jacobian(jac_aa, jac_al, jac_ll)

        torque = wp.quat_rotate(rot, wp.spatial_top(w))
        force = wp.quat_rotate(rot, wp.spatial_bottom(w))
        if buoyancy_mode != 0 and per_triangle == 0.0:
            fb = rho * gravity * body_volume[b] * up
            lever = wp.quat_rotate(rot, body_volume_centroid[b] - com)
            force = force + fb
            torque = torque + wp.cross(lever, fb)
        if overwrite != 0:
            body_f[b] = wp.spatial_vector(torque, force)
        else:
            body_f[b] = body_f[b] + wp.spatial_vector(torque, force)

    key = ("eval_water_exact" if exact else "eval_water_centroid") + ("_implicit" if jacobian else "")
    key += ("_planar" if planar_only else "") + ("_masked" if masked else "")
    return wp.Kernel(eval_water, key=key, module=module)


#: The water kernel of each drag rule (``Water.drag_rule``): same arguments; the ``_implicit`` ones also write the
#: drag Jacobian (``Water.drag_integration = "implicit"``).
eval_water_centroid = _water_kernel(False, False)
eval_water_exact = _water_kernel(True, False)
eval_water_centroid_implicit = _water_kernel(False, True)
eval_water_exact_implicit = _water_kernel(True, True)
#: ``eval_water_exact_implicit`` with every body on the fast path (its conditions hold for the whole launch).
eval_water_exact_implicit_planar = _water_kernel(True, True, planar_only=True)
