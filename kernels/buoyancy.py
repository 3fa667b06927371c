"""Hydrostatic pressure on mesh triangles (the per-triangle buoyancy of ``kernels/water.py``): the exact force and
moment of pressure ``rho g e`` (depth ``e``, linear over a flat triangle) on a whole triangle, and on its part
under the surface (clipped at the waterline), with the wet fraction of its area; the clipping's helpers.
"""

from typing import Any

import warp as wp


@wp.func
def odd_corner_first(v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, e0: float, e1: float, e2: float, lone_wet: bool):
    """The corners and depths turned (keeping the winding) so that the odd one out comes first: the lone wet corner
    (``lone_wet``) or the lone dry one."""
    a = v0
    b = v1
    c = v2
    ea = e0
    eb = e1
    ec = e2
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
    return a, b, c, ea, eb, ec


@wp.func
def wet_corners(e0: float, e1: float, e2: float):
    """How many corners are under water (depth >= 0)."""
    n_wet = int(0)
    if e0 >= 0.0:
        n_wet += 1
    if e1 >= 0.0:
        n_wet += 1
    if e2 >= 0.0:
        n_wet += 1
    return n_wet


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
def corner_depths(depth: float, up: wp.vec3, v0: wp.vec3, v1: wp.vec3, v2: wp.vec3):
    """Each corner's depth below the surface, given the frame origin's ``depth`` and the up direction ``up``."""
    return depth - wp.dot(up, v0), depth - wp.dot(up, v1), depth - wp.dot(up, v2)


@wp.func
def lead_count(u0: float, u1: float, u2: float):
    """How many of a triangle's corner values lead (``u > 0``): 0 none, 3 all, else the part the sign change cuts."""
    n = int(0)
    if u0 > 0.0:
        n += 1
    if u1 > 0.0:
        n += 1
    if u2 > 0.0:
        n += 1
    return n


@wp.func
def odd_sign_first(p0: Any, p1: Any, p2: Any, u0: float, u1: float, u2: float, lone: bool):
    """The corners (vectors of one type: 3D, or a plane's 2D coordinates) and their values turned so that the one
    whose sign (``u > 0``) differs from the other two comes first: the lone positive one (``lone``) or the lone
    non-positive one (branch-free selects)."""
    odd0 = (u0 > 0.0) == lone
    odd1 = (u1 > 0.0) == lone
    pk = wp.where(odd0, p0, wp.where(odd1, p1, p2))
    pj = wp.where(odd0, p1, wp.where(odd1, p2, p0))
    pl = wp.where(odd0, p2, wp.where(odd1, p0, p1))
    uk = wp.where(odd0, u0, wp.where(odd1, u1, u2))
    uj = wp.where(odd0, u1, wp.where(odd1, u2, u0))
    ul = wp.where(odd0, u2, wp.where(odd1, u0, u1))
    return pk, pj, pl, uk, uj, ul


@wp.func
def wet_pieces(v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, e0: float, e1: float, e2: float, area: float):
    """The part of a triangle under water (depth ``e >= 0``) as at most two triangles: their count, then each one's
    corners and area (the second unused below two). A lone wet corner gives one, a lone dry corner a quad of two."""
    n = int(0)
    a0 = v0
    b0 = v1
    c0 = v2
    s0 = area
    a1 = v0
    b1 = v1
    c1 = v2
    s1 = float(0.0)
    n_wet = wet_corners(e0, e1, e2)
    if n_wet == 3:
        n = 1
    elif n_wet > 0:
        lone_wet = n_wet == 1
        a, b, c, ea, eb, ec = odd_corner_first(v0, v1, v2, e0, e1, e2, lone_wet)
        t_ab = ea / (ea - eb)
        t_ac = ea / (ea - ec)
        pab = a + (b - a) * t_ab
        pac = a + (c - a) * t_ac
        if lone_wet:
            n = 1
            a0 = a
            b0 = pab
            c0 = pac
            s0 = area * t_ab * t_ac
        else:
            n = 2
            a0 = b
            b0 = c
            c0 = pac
            s0 = area * (1.0 - t_ac)
            a1 = b
            b1 = pac
            c1 = pab
            s1 = area * t_ac * (1.0 - t_ab)
    return n, a0, b0, c0, s0, a1, b1, c1, s1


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
    n_wet = wet_corners(e0, e1, e2)
    if n_wet == 3:
        w = pressure_on_triangle(v0, v1, v2, e0, e1, e2, rho_g)
        frac = 1.0
    elif n_wet > 0:
        lone_wet = n_wet == 1
        a, b, c, ea, eb, ec = odd_corner_first(v0, v1, v2, e0, e1, e2, lone_wet)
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
