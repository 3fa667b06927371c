"""The rows and blocks of the direct hinge solve (:mod:`.articulation_direct`): each hinge's constraint rows'
Jacobian ``G = [[X, s 1], [N, 0]]`` on a body (``s = -1`` on the parent, ``+1`` on the child), the moves of unit
multipliers ``W G^T``, the blocks of ``G W G^T`` and the bodies' corrections; and the differential of the rotation
update, with which a Jacobian taken at an iterate is Newton's. Each is exact as written (float32 rounding)."""

import warp as wp

from .block6 import matvec6

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.func
def normal_to(a: wp.vec3):
    """A unit vector normal to the unit vector ``a``: ``a`` crossed with the world axis least aligned with it."""
    e = wp.vec3(1.0, 0.0, 0.0)
    if wp.abs(a[1]) < wp.abs(a[0]) and wp.abs(a[1]) <= wp.abs(a[2]):
        e = wp.vec3(0.0, 1.0, 0.0)
    elif wp.abs(a[2]) < wp.abs(a[0]) and wp.abs(a[2]) < wp.abs(a[1]):
        e = wp.vec3(0.0, 0.0, 1.0)
    return wp.normalize(wp.cross(a, e))


@wp.func
def step_turn(qd: wp.spatial_vector, dphi: wp.vec3, dt: float):
    """A body's rotation vector over the step at an iterate: its free turn ``omega dt`` plus the corrections'
    ``dphi`` (what :func:`.articulation.turned` turns the step's start by)."""
    return wp.spatial_top(qd) * dt + dphi


@wp.func
def turn_differential(phi: wp.vec3):
    """The differential of :func:`.articulation.turned`'s rotation in its rotation vector ``phi``: a change
    ``dphi`` turns the result further by ``(dphi + a x dphi) / (1 + |a|^2)``, ``a = phi / 2`` (world frame)."""
    a = 0.5 * phi
    return (wp.identity(n=3, dtype=float) + wp.skew(a)) / (1.0 + wp.dot(a, a))


@wp.func
def masked_block(A: wp.spatial_matrix, row_on: bool, col_on: bool):
    """``A`` with its angle row (row 5) zeroed unless ``row_on`` and its angle column unless ``col_on``: a hinge
    whose angle row is out of the system couples through it with nothing."""
    M = A
    for i in range(6):
        if not row_on:
            M[5, i] = 0.0
        if not col_on:
            M[i, 5] = 0.0
    return M


@wp.func
def spatial_inverse_mass(inv_inertia_w: wp.mat33, inv_mass_w: wp.mat33):
    """The 6x6 inverse mass ``diag(inv_inertia_w, inv_mass_w)`` (rows and columns angular then linear)."""
    W = wp.spatial_matrix()
    for i in range(3):
        for j in range(3):
            W[i, j] = inv_inertia_w[i, j]
            W[i + 3, j + 3] = inv_mass_w[i, j]
    return W


@wp.func
def unit_moves(W: wp.spatial_matrix, G: wp.spatial_matrix, s: float):
    """``W G^T`` for ``G = [[X, s 1], [N, 0]]`` (one body's rows of a hinge; ``X`` and ``N`` read from ``G``'s
    first three columns), element by element: the body's (angular, linear) moves of a unit multiplier on each
    row."""
    M = wp.spatial_matrix()
    for i in range(6):
        for j in range(3):
            M[i, j] = (W[i, 0] * G[j, 0] + W[i, 1] * G[j, 1] + W[i, 2] * G[j, 2]) + s * W[i, j + 3]
            M[i, j + 3] = W[i, 0] * G[j + 3, 0] + W[i, 1] * G[j + 3, 1] + W[i, 2] * G[j + 3, 2]
    return M


@wp.func
def add_jac_times_moves(A: wp.spatial_matrix, G: wp.spatial_matrix, s: float, K: wp.spatial_matrix, lower: bool):
    """``A + G K`` for ``G = [[X, s 1], [N, 0]]`` (as :func:`unit_moves` reads it): one shared body's part of a
    block of ``J W J^T``; with ``lower`` only the lower triangle (a diagonal block: symmetric, mirrored after)."""
    B = A
    for i in range(3):
        for j in range(6):
            if j <= i or not lower:
                B[i, j] = B[i, j] + ((G[i, 0] * K[0, j] + G[i, 1] * K[1, j] + G[i, 2] * K[2, j]) + s * K[i + 3, j])
            if j <= i + 3 or not lower:
                B[i + 3, j] = B[i + 3, j] + (G[i + 3, 0] * K[0, j] + G[i + 3, 1] * K[1, j] + G[i + 3, 2] * K[2, j])
    return B


@wp.func
def mirror_lower(A: wp.spatial_matrix):
    """``A`` with its upper triangle set to its lower one's transpose."""
    B = A
    for i in range(6):
        for j in range(6):
            if j > i:
                B[i, j] = A[j, i]
    return B


@wp.func
def add_moves(
    move_p: wp.spatial_matrix,
    move_c: wp.spatial_matrix,
    lam: wp.spatial_vector,
    bp: int,
    bc: int,
    # outputs
    body_dx: wp.array(dtype=wp.vec3),
    body_dphi: wp.array(dtype=wp.vec3),
):
    """Adds the moves of a hinge's multipliers ``lam`` (its unit moves ``W G^T`` on the parent and the child times
    ``lam``) to the two bodies' corrections."""
    mp = matvec6(move_p, lam)
    mc = matvec6(move_c, lam)
    body_dx[bp] = body_dx[bp] + wp.spatial_bottom(mp)
    body_dphi[bp] = body_dphi[bp] + wp.spatial_top(mp)
    body_dx[bc] = body_dx[bc] + wp.spatial_bottom(mc)
    body_dphi[bc] = body_dphi[bc] + wp.spatial_top(mc)
