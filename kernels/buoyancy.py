"""Hydrostatic pressure on mesh triangles (the per-triangle buoyancy of ``kernels/water.py``): the exact force and
moment of pressure ``rho g e`` (depth ``e``, linear over a flat triangle) on a whole triangle, and on its part
under the surface (clipped at the waterline), with the wet fraction of its area; the clipping's helpers.
"""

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
