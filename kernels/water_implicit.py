"""Implicit drag (``[water] drag_integration = "implicit"``): the drag's exact velocity Jacobian per body, and the
linearly implicit midpoint velocity step that uses it.

The pressure drag ``-(k u^2 + c u) n`` on a flat face's leading part (``u > 0``) has, per unit area, the Jacobian
``-(2 k u + c) h h^T`` with respect to the body twist ``(omega, v)``, ``h = (r x n, n)``; over a triangle on which
``u`` is linear the weight ``w = 2 k u + c`` is linear too, so ``int w``, ``int w (n x r)`` and
``int w (n x r)(n x r)^T`` over the leading part are closed forms (:func:`piece_moments`), exact as the drag is.
With the drag evaluated at the step's start twist ``xi`` (the mean velocity of the last step, half a step behind
the positions), :func:`eval_implicit_drag` replaces each body's wrench by the one with which the explicit
unconstrained step (warp.sim's, or the added-mass one) makes the velocity change ``dxi = (M - dt J / 2)^-1 dt F``:
the drag at ``xi + dxi / 2``, the velocity at the positions' time, linearized. Second order, A-stable (``J`` is
symmetric negative semidefinite), exact for a plate's quadratic decay ``v / (1 + k v dt / m)``. Skin friction stays
explicit. Rationale and measurements: ``docs/design/water.md``, "Implicit drag".
"""

import warp as wp

from .block6 import matvec6, rotated_sym6, spd_inverse6
from .buoyancy import lead_count, odd_sign_first
from .listed import listed_body

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.func
def piece_moments(p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, w0: float, w1: float, w2: float, area: float):
    """``int w dA``, ``int w r dA`` and ``int w r r^T dA`` over a triangle on which ``w`` is linear (corner values
    ``w_i``, corners ``p_i``): from ``int l_i l_j l_k dA = area (1 + d_ij + d_jk + d_ik + 2 d_ijk) / 60``
    (barycentric ``l``), ``60 / area int w r r^T = sum_i (S + 2 w_i) p_i p_i^T + S P P^T + Q P^T + P Q^T`` with
    ``S = sum w_i``, ``P = sum p_i``, ``Q = sum w_i p_i`` (every term symmetric as rounded)."""
    s = w0 + w1 + w2
    psum = p0 + p1 + p2
    q = w0 * p0 + w1 * p1 + w2 * p2
    a0 = area * s / 3.0
    a1 = (area / 12.0) * (s * psum + q)
    a2 = (area / 60.0) * (
        (s + 2.0 * w0) * wp.outer(p0, p0)
        + (s + 2.0 * w1) * wp.outer(p1, p1)
        + (s + 2.0 * w2) * wp.outer(p2, p2)
        + s * wp.outer(psum, psum)
        + (wp.outer(q, psum) + wp.outer(psum, q))
    )
    return a0, a1, a2


@wp.func
def leading_moments(
    p0: wp.vec3,
    p1: wp.vec3,
    p2: wp.vec3,
    u0: float,
    u1: float,
    u2: float,
    area: float,
    k_quad: float,
    c_lin: float,
):
    """:func:`piece_moments` of ``w = 2 k_quad u + c_lin`` over the leading part (``u > 0``) of a triangle with
    linear ``u``: the whole, a leading corner, or the whole less a trailing corner (the split of
    ``water.leading_drag``; at the cuts ``u = 0``, ``w = c_lin``)."""
    n_lead = lead_count(u0, u1, u2)
    a0 = float(0.0)
    a1 = wp.vec3(0.0)
    a2 = wp.mat33(0.0)
    if n_lead > 0:
        a0, a1, a2 = piece_moments(
            p0, p1, p2, 2.0 * k_quad * u0 + c_lin, 2.0 * k_quad * u1 + c_lin, 2.0 * k_quad * u2 + c_lin, area
        )
    if n_lead > 0 and n_lead < 3:
        lone = n_lead == 1
        pk, pj, pl, uk, uj, ul = odd_sign_first(p0, p1, p2, u0, u1, u2, lone)
        t_j = uk / (uk - uj)
        t_l = uk / (uk - ul)
        c0, c1, c2 = piece_moments(
            pk, pk + t_j * (pj - pk), pk + t_l * (pl - pk), 2.0 * k_quad * uk + c_lin, c_lin, c_lin, area * t_j * t_l
        )
        if lone:
            a0 = c0
            a1 = c1
            a2 = c2
        else:
            a0 = a0 - c0
            a1 = a1 - c1
            a2 = a2 - c2
    return a0, a1, a2


@wp.func
def face_blocks(a0: float, a1: wp.vec3, a2: wp.mat33, normal: wp.vec3):
    """The blocks of ``int w h h^T dA`` of a flat face, ``h = (r x n, n) = (-(n x r), n)``, from the moments of
    ``w`` over the face's points crossed with its normal, ``a1 = int w (n x r)`` and ``a2 = int w (n x r)(n x r)^T``
    (:func:`leading_moments` given the corners ``n x p_i``: its cuts are linear in the corners): angular-angular
    ``a2``, angular-linear ``-a1 n^T`` and linear-linear ``a0 n n^T``."""
    return a2, -wp.outer(a1, normal), a0 * wp.outer(normal, normal)


@wp.func
def assemble_jacobian(aa: wp.mat33, al: wp.mat33, ll: wp.mat33):
    """The 6x6 drag Jacobian ``-[[aa, al], [al^T, ll]]`` (rows and columns: angular, then linear)."""
    J = wp.spatial_matrix()
    for i in range(3):
        for j in range(3):
            J[i, j] = -aa[i, j]
            J[i, j + 3] = -al[i, j]
            J[j + 3, i] = -al[i, j]
            J[i + 3, j + 3] = -ll[i, j]
    return J


def _implicit_drag_kernel(masked: bool = False, module=None):
    """``eval_implicit_drag``; with ``masked`` thread ``b`` evaluates body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; ``kernels/impacts.py`` builds that one, in its ``module``: this one
    ignores ``copy_list``)."""

    def eval_implicit_drag(
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_mass: wp.array(dtype=float),
        body_inertia: wp.array(dtype=wp.mat33),
        body_added_mass: wp.array(dtype=wp.mat33),
        body_added_inertia: wp.array(dtype=wp.mat33),
        body_drag_jac: wp.array(dtype=wp.spatial_matrix),
        gravity: wp.vec3,
        added_mass: int,
        dt: float,
        body_kick: wp.array(dtype=float),
        kick_per_body: int,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_f: wp.array(dtype=wp.spatial_vector),
        body_inv_mass6: wp.array(dtype=wp.spatial_matrix),
    ):
        """Per body: the wrench ``body_f`` (world; torque about the centre of mass, force) replaced by the one whose
        explicit step gives the linearly implicit velocity change (body frame, ``xi = (omega, v)``):
        ``(M - dt J / 2) dxi = dt F``, ``F = (R^T t - w x I w, R^T f + m R^T g)`` (the explicit step's
        whole right-hand side: gravity and the gyroscopic term included), ``M = diag(I, m)`` or, with ``added_mass``,
        ``diag(I + D, m 1 + A)`` (``body_added_*`` read only then); then ``t' = R (M_w dw / dt + w x I w)``,
        ``f' = R (M_v dv / dt) - m g``. ``body_inv_mass6`` gets ``(M - dt J / 2)^-1`` in the world frame, the inverse
        mass with which the hinge projection moves the body (so that its impulses see the drag as the free step does).
        With ``kick_per_body`` the velocity change spans ``body_kick[b]`` seconds instead of ``dt`` (a kick between
        steps of unequal lengths, refined impacts: ``(M - k J / 2) dxi = k F``), the wrench still that of a step ``dt``.
        """
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        rot = wp.transform_get_rotation(body_q[b])
        qd = body_qd[b]
        f = body_f[b]
        m = body_mass[b]
        inertia = body_inertia[b]
        wb = wp.quat_rotate_inv(rot, wp.spatial_top(qd))
        gyro = wp.cross(wb, inertia * wb)
        tb = wp.quat_rotate_inv(rot, wp.spatial_top(f)) - gyro
        fb = wp.quat_rotate_inv(rot, wp.spatial_bottom(f) + m * gravity)
        kick = dt
        if kick_per_body != 0:
            kick = body_kick[b]
        rhs = kick * wp.spatial_vector(tb, fb)
        m_ang = inertia
        m_lin = wp.diag(wp.vec3(m))
        if added_mass != 0:
            m_ang = inertia + body_added_inertia[b]
            m_lin = m_lin + body_added_mass[b]
        K = (-0.5 * kick) * body_drag_jac[b]
        for i in range(3):
            for j in range(3):
                K[i, j] = K[i, j] + m_ang[i, j]
                K[i + 3, j + 3] = K[i + 3, j + 3] + m_lin[i, j]
        K_inv = spd_inverse6(K)
        x = matvec6(K_inv, rhs)
        torque = wp.quat_rotate(rot, m_ang * wp.spatial_top(x) / dt + gyro)
        force = wp.quat_rotate(rot, m_lin * wp.spatial_bottom(x) / dt) - m * gravity
        body_f[b] = wp.spatial_vector(torque, force)
        # the world-frame inverse R6 K^-1 R6^T
        body_inv_mass6[b] = rotated_sym6(wp.quat_to_matrix(rot), K_inv)

    return wp.Kernel(eval_implicit_drag, key="eval_implicit_drag" + ("_masked" if masked else ""), module=module)


eval_implicit_drag = _implicit_drag_kernel()
