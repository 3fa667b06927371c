"""The water's fast path for a wholly wet body with the pressure drag alone (``c_lin = 0``, no skin friction): each
triangle's drag Jacobian from moments in its own plane, and the drag wrench from the Jacobian.

In a flat triangle's plane the points crossed with its normal are ``n x r = T c`` (``T = [t1, t2]``, ``c`` in 2D),
so the Jacobian's weight moments ``int w``, ``int w c`` and ``int w c c^T`` (a 2x2) are a fifth of the 3D ones
(:func:`planar_moments`); :func:`planar_blocks` lifts them to the 3x3 blocks of ``water_implicit.face_blocks``,
symmetric as rounded. The quadratic drag is homogeneous of degree 2 in the twist, so ``F = J xi / 2`` exactly
(Euler; the leading part's edge ``u = 0`` adds nothing): the same wrench as ``water.leading_drag``, to rounding.
Rationale and measurements: ``docs/design/throughput.md``, "0.6.0".
"""

import warp as wp

from .buoyancy import lead_count, odd_sign_first


@wp.func
def piece_moments2(p0: wp.vec2, p1: wp.vec2, p2: wp.vec2, w0: float, w1: float, w2: float, area: float):
    """``int w``, ``int w p`` and ``int w p p^T`` (as ``(xx, xy, yy)``) over a triangle with linear ``w`` (corners
    ``p_i`` in 2D): ``water_implicit.piece_moments`` in the plane."""
    s = w0 + w1 + w2
    ps = p0 + p1 + p2
    q = w0 * p0 + w1 * p1 + w2 * p2
    a0 = area * s / 3.0
    a1 = (area / 12.0) * (s * ps + q)
    d0 = s + 2.0 * w0
    d1 = s + 2.0 * w1
    d2 = s + 2.0 * w2
    xx = d0 * p0[0] * p0[0] + d1 * p1[0] * p1[0] + d2 * p2[0] * p2[0] + s * ps[0] * ps[0] + 2.0 * q[0] * ps[0]
    xy = d0 * p0[0] * p0[1] + d1 * p1[0] * p1[1] + d2 * p2[0] * p2[1] + s * ps[0] * ps[1]
    xy = xy + (q[0] * ps[1] + ps[0] * q[1])
    yy = d0 * p0[1] * p0[1] + d1 * p1[1] * p1[1] + d2 * p2[1] * p2[1] + s * ps[1] * ps[1] + 2.0 * q[1] * ps[1]
    return a0, a1, (area / 60.0) * wp.vec3(xx, xy, yy)


@wp.func
def planar_moments(c0: wp.vec2, c1: wp.vec2, c2: wp.vec2, u0: float, u1: float, u2: float, area: float, k2: float):
    """:func:`piece_moments2` of ``w = k2 u`` (``k2 = 2 k_quad``) over the leading part (``u > 0``) of a triangle
    with linear ``u``: the whole, a leading corner, or the whole less a trailing corner (``water.leading_drag``'s
    split; ``w = 0`` at the cuts)."""
    n_lead = lead_count(u0, u1, u2)
    a0 = float(0.0)
    a1 = wp.vec2(0.0)
    a2 = wp.vec3(0.0)
    if n_lead > 0:
        a0, a1, a2 = piece_moments2(c0, c1, c2, k2 * u0, k2 * u1, k2 * u2, area)
    if n_lead > 0 and n_lead < 3:
        lone = n_lead == 1
        ck, cj, cl, uk, uj, ul = odd_sign_first(c0, c1, c2, u0, u1, u2, lone)
        t_j = uk / (uk - uj)
        t_l = uk / (uk - ul)
        b0, b1, b2 = piece_moments2(ck, ck + t_j * (cj - ck), ck + t_l * (cl - ck), k2 * uk, 0.0, 0.0, area * t_j * t_l)
        if lone:
            a0 = b0
            a1 = b1
            a2 = b2
        else:
            a0 = a0 - b0
            a1 = a1 - b1
            a2 = a2 - b2
    return a0, a1, a2


@wp.func
def planar_blocks(a0: float, a1: wp.vec2, a2: wp.vec3, t1: wp.vec3, t2: wp.vec3, normal: wp.vec3):
    """``water_implicit.face_blocks`` from the plane's moments: angular-angular ``T a2 T^T`` (symmetric as rounded:
    each term is), angular-linear ``-(T a1) n^T``, linear-linear ``a0 n n^T``."""
    cross12 = wp.outer(t1, t2) + wp.outer(t2, t1)
    aa = (a2[0] * wp.outer(t1, t1) + a2[2] * wp.outer(t2, t2)) + a2[1] * cross12
    return aa, -wp.outer(a1[0] * t1 + a1[1] * t2, normal), a0 * wp.outer(normal, normal)


@wp.func
def plane_coordinates(p: wp.vec3, normal: wp.vec3, t1: wp.vec3, t2: wp.vec3):
    """``n x p`` in the plane's basis ``(t1, t2)``: the 2D point whose moments :func:`planar_moments` takes."""
    c = wp.cross(normal, p)
    return wp.vec2(wp.dot(c, t1), wp.dot(c, t2))
