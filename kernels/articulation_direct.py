"""Hinge constraints of each animat projected jointly (a direct solve), one thread per copy.

The opt-in alternative to :mod:`.articulation`'s Gauss-Seidel projection (``SolverConfig(solver="direct")``,
``[simulation] joint_solver = "direct"``). Per copy and physics step, Newton iterations on all the copy's hinge rows
at once (per hinge: 3 rows hinge points coincide, 2 rows axes aligned, at most 1 angle row: a hard limit where
violated, an inequality whose multiplier never pulls (released one at a time), else the servo of XPBD compliance
``1 / (ke dt^2)``), each solving ``(J W J^T + alpha) dlambda = -C - alpha lambda`` exactly, until every residual is
at float32 rounding (``newton_tolerance``) or ``newton_iterations`` are done. ``J`` is the step's start's (SHAKE's
chord: factored once a step, again when an angle row switches); after ``newton_relinearize_after`` iterations only
Newton's follow (``J`` the iterate's), while the residual shrinks and no body turns over ``RELINEARIZE_MAX_TURN``.
Block Cholesky (``block6``) within each block row's envelope, the hinges in :func:`elimination_order` (reverse
Cuthill-McKee): the fish's chain and the frog's tree are a band two hinges wide (Baraff 1996). The first guess is
the last step's hinge-point and axis multipliers unless an angle row was active or the Jacobian re-evaluated then.
Velocities as Gauss-Seidel's (``omega = omega_free + dphi / dt``, ``v = v_free + dx / dt``). Measurements:
``docs/design/throughput.md``, "A direct hinge solve", "0.7.0", "0.7.1", "0.7.2".
"""

import warp as wp

from .articulation import com_of, inv_inertia_world, store_projected_twist, turned
from .block6 import (
    cholesky6,
    from_blocks6,
    lower_inverse6,
    matvec6,
    matvec6_lower,
    matvec6_t,
    matvec6_t_lower,
    mul6_nt,
    mul6_nt_lower,
    mul6_nt_tril,
)
from .direct_rows import (
    add_jac_times_moves,
    add_moves,
    masked_block,
    mirror_lower,
    normal_to,
    spatial_inverse_mass,
    step_turn,
    turn_differential,
    unit_moves,
)
from .joints import angle_of_half, hinge_half_angle

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})

#: Angle-row kinds (``hinge_kind``): none; the lower or upper hard limit (compliance 0); the servo (compliance
#: ``1 / (ke dt^2)``); a limit released this iteration (its multiplier summed over the step would pull: the row is
#: out of the system and its summed multiplier taken back, the other rows solved for that move). Limits are released
#: one at a time, the one that would pull most first: all at once cycled between two sets of active limits where a
#: frog hit several in one step.
ANGLE_NONE = wp.constant(0)
ANGLE_LOWER = wp.constant(1)
ANGLE_UPPER = wp.constant(2)
ANGLE_SERVO = wp.constant(3)
ANGLE_RELEASE = wp.constant(4)
#: No Newton iterations where a body's step turns it by more than this, rad: ``turned``'s rotation angle
#: ``2 atan(|phi| / 2)`` saturates, its differential shrinks as ``1 / (1 + |phi / 2|^2)``, and Newton's steps grow
#: without bound (an evolved frog's foot at a 17-rad free turn ended at 182 rad, and 32 chord iterations drifted
#: another to 52 rad where 8 leave it near 17).
RELINEARIZE_MAX_TURN = wp.constant(1.0)


def elimination_order(parent: list, child: list) -> list:
    """The order of one copy's hinges in the factorization: reverse Cuthill-McKee on the graph of hinges that share a
    body (breadth first from a hinge of least degree, neighbours by degree, reversed), per connected part: a chain
    and a tree of two chains give a band two hinges wide."""
    nh = len(parent)
    adj = [[g for g in range(nh) if g != h and {parent[g], child[g]} & {parent[h], child[h]}] for h in range(nh)]
    order, seen = [], [False] * nh
    while len(order) < nh:
        start = min((h for h in range(nh) if not seen[h]), key=lambda h: (len(adj[h]), h))
        seen[start] = True
        part = [start]
        for h in part:
            for g in sorted(adj[h], key=lambda g: (len(adj[g]), g)):
                if not seen[g]:
                    seen[g] = True
                    part.append(g)
        order.extend(reversed(part))
    return order


def envelope_first(parent: list, child: list, order: list) -> list:
    """Per block ``h`` of the factorization (the hinge ``order[h]``), the first block ``g <= h`` whose hinge shares a
    body with it: where its rows' envelope starts (one copy's topology, the same for every copy)."""
    bodies = [{parent[order[h]], child[order[h]]} for h in range(len(order))]
    return [next(g for g in range(h + 1) if bodies[g] & bodies[h]) for h in range(len(order))]


@wp.func
def matrix_kind(kind: int):
    """What an angle row puts into ``J W J^T``: 0 nothing (an identity row), 1 a limit, 2 the servo (compliance)."""
    m = int(0)
    if kind == ANGLE_LOWER or kind == ANGLE_UPPER:
        m = 1
    elif kind == ANGLE_SERVO:
        m = 2
    return m


def _direct_solver(added_mass: bool, mass6: bool = False, masked: bool = False, module=None):
    """``solve_hinges_direct`` (scalar inverse masses), with ``added_mass`` ``solve_hinges_direct_added_mass``, with
    ``mass6`` ``solve_hinges_direct_mass6`` (each body's world-frame 6x6 inverse mass ``body_inv_mass6``); with
    ``masked`` thread ``n`` solves copy ``copy_list[n]`` (-1: none; ``kernels/impacts.py`` builds those, in its
    ``module``: the unmasked kernels ignore ``copy_list`` and compile without it)."""

    def solve_hinges_direct(
        body_q_prev: wp.array(dtype=wp.transform),
        body_qd_start: wp.array(dtype=wp.spatial_vector),
        body_com: wp.array(dtype=wp.vec3),
        body_inv_mass: wp.array(dtype=float),
        body_inv_inertia: wp.array(dtype=wp.mat33),
        body_eff_inv_mass: wp.array(dtype=wp.mat33),
        body_inv_mass6: wp.array(dtype=wp.spatial_matrix),
        hinge_parent: wp.array(dtype=wp.int32),
        hinge_child: wp.array(dtype=wp.int32),
        hinge_X_p: wp.array(dtype=wp.transform),
        hinge_X_c: wp.array(dtype=wp.transform),
        hinge_axis: wp.array(dtype=wp.vec3),
        hinge_lower: wp.array(dtype=float),
        hinge_upper: wp.array(dtype=float),
        hinge_limit_ke: wp.array(dtype=float),
        hinge_servo_ke: wp.array(dtype=float),
        hinge_target: wp.array(dtype=float),
        hinge_order: wp.array(dtype=wp.int32),
        block_first: wp.array(dtype=wp.int32),
        hinge_multiplier_start: wp.array(dtype=wp.spatial_vector),
        hinge_limit_half: wp.array(dtype=wp.vec4),
        hinges_per_copy: int,
        bodies_per_copy: int,
        newton_iterations: int,
        newton_tolerance: float,
        relinearize_after: int,
        scratch_slots: int,
        copy_list: wp.array(dtype=wp.int32),
        dt: float,
        # outputs
        hinge_lambda: wp.array(dtype=float),
        hinge_limit_lambda: wp.array(dtype=float),
        hinge_kind: wp.array(dtype=wp.int32),
        hinge_factored: wp.array(dtype=wp.int32),
        block_jac: wp.array(dtype=wp.spatial_matrix),
        block_axes: wp.array(dtype=wp.mat33),
        block_move: wp.array(dtype=wp.spatial_matrix),
        block_matrix: wp.array(dtype=wp.spatial_matrix),
        block_factor: wp.array(dtype=wp.spatial_matrix),
        block_factor_inv: wp.array(dtype=wp.spatial_matrix),
        block_rhs: wp.array(dtype=wp.spatial_vector),
        block_sol: wp.array(dtype=wp.spatial_vector),
        body_dx: wp.array(dtype=wp.vec3),
        body_dphi: wp.array(dtype=wp.vec3),
        body_inv_inertia_w: wp.array(dtype=wp.mat33),
        body_inv_mass_w: wp.array(dtype=wp.mat33),
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_prev: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
        body_iterate: wp.array(dtype=wp.transform),
        hinge_multiplier: wp.array(dtype=wp.spatial_vector),
    ):
        n = wp.tid()
        if wp.static(masked):  # thread n: the n-th listed copy
            n = copy_list[n]
            if n < 0:
                return
        nh = hinges_per_copy
        h0 = n * nh
        b0 = n * bodies_per_copy
        # the copy's scratch: its slot's first block, its block matrices (row-major) and its bodies' iterates (on the
        # CPU a launch runs its threads one after another, so one slot serves them all and stays in cache)
        slot = n % scratch_slots
        v0 = slot * nh
        m0 = slot * nh * nh
        i0 = slot * bodies_per_copy - b0  # body b's iterate: body_iterate[b + i0]

        for k in range(bodies_per_copy):
            b = b0 + k
            body_dx[b] = wp.vec3(0.0)
            body_dphi[b] = wp.vec3(0.0)
            q0 = wp.transform_get_rotation(body_q_prev[b])
            if wp.static(not mass6):
                body_inv_inertia_w[b] = inv_inertia_world(q0, body_inv_inertia[b])
            if wp.static(added_mass and not mass6):
                body_inv_mass_w[b] = inv_inertia_world(q0, body_eff_inv_mass[b])

        worst_last = float(0.0)  # the residuals' largest at the last iterate and at the one before
        worst_before = float(0.0)
        stop = bool(False)
        for it in range(newton_iterations + 1):
            # the rows' Jacobians G (rows: 3 hinge points, 2 axes, the angle; columns: angular then linear) on the
            # parent and the child and the moves of unit multipliers, W G^T: the step's start's (the chord), or, from
            # iteration ``relinearize_after`` on, the iterate's with respect to the corrections (dphi, dx) as Newton's
            # (turned's differential in the angular columns)
            relinearize = it == 0
            if it >= relinearize_after and it < newton_iterations:
                # beyond the chord's iterations only Newton's, while the residual shrinks and no body turns so far that
                # the rotation update saturates; else the solve ends at this iterate
                relinearize = it == relinearize_after or worst_last < worst_before
                for k in range(bodies_per_copy):
                    b = b0 + k
                    if wp.length(step_turn(body_qd[b], body_dphi[b], dt)) > RELINEARIZE_MAX_TURN:
                        relinearize = False
                stop = not relinearize
            if relinearize:
                for h in range(nh):
                    j = h0 + hinge_order[h]
                    bp = hinge_parent[j]
                    bc = hinge_child[j]
                    hinge_factored[j] = -1  # nothing factored yet
                    q0p = wp.transform_get_rotation(body_q_prev[bp])
                    q0c = wp.transform_get_rotation(body_q_prev[bc])
                    Tp = wp.identity(n=3, dtype=float)
                    Tc = Tp
                    if it == 0:
                        hinge_lambda[j] = 0.0
                        hinge_limit_lambda[j] = 0.0
                    else:  # the summed multipliers then act along other rows: no first guess for the next step
                        summed = hinge_multiplier[j]
                        summed[5] = 1.0
                        hinge_multiplier[j] = summed
                        phip = step_turn(body_qd[bp], body_dphi[bp], dt)
                        phic = step_turn(body_qd[bc], body_dphi[bc], dt)
                        q0p = turned(q0p, phip)
                        q0c = turned(q0c, phic)
                        Tp = turn_differential(phip)
                        Tc = turn_differential(phic)
                    rp = wp.quat_rotate(q0p, wp.transform_get_translation(hinge_X_p[j]) - body_com[bp])
                    rc = wp.quat_rotate(q0c, wp.transform_get_translation(hinge_X_c[j]) - body_com[bc])
                    a0 = wp.quat_rotate(q0p * wp.transform_get_rotation(hinge_X_p[j]), hinge_axis[j])
                    n1 = normal_to(a0)
                    n2 = wp.cross(a0, n1)
                    # G = [[X, s 1], [N, 0]]: hinge points (C = P_c - P_p; dP = dx + dphi x r: X = s [r]x, s = -1 on
                    # the parent, +1 on the child); axes (C = n . (a_c x a_p), n normal to the axis; dC = n . (dphi_p
                    # - dphi_c)) and the angle (dtheta = a . (dphi_c - dphi_p)): N's rows n1, n2, -a on the parent,
                    # their negatives on the child; at an iterate the angular columns times turned's differential
                    Xp = wp.skew(rp)
                    Xc = -wp.skew(rc)
                    Np = wp.mat33(n1[0], n1[1], n1[2], n2[0], n2[1], n2[2], -a0[0], -a0[1], -a0[2])
                    block_axes[v0 + h] = Np
                    Nc = -Np
                    if it > 0:
                        Xp = Xp * Tp
                        Np = Np * Tp
                        Xc = Xc * Tc
                        Nc = Nc * Tc
                    eye = wp.identity(n=3, dtype=float)
                    zero = wp.mat33(0.0)
                    Wp = wp.spatial_matrix()
                    Wc = wp.spatial_matrix()
                    if wp.static(mass6):
                        Wp = body_inv_mass6[bp]
                        Wc = body_inv_mass6[bc]
                    elif wp.static(added_mass):
                        Wp = spatial_inverse_mass(body_inv_inertia_w[bp], body_inv_mass_w[bp])
                        Wc = spatial_inverse_mass(body_inv_inertia_w[bc], body_inv_mass_w[bc])
                    else:
                        Wp = spatial_inverse_mass(body_inv_inertia_w[bp], wp.diag(wp.vec3(body_inv_mass[bp])))
                        Wc = spatial_inverse_mass(body_inv_inertia_w[bc], wp.diag(wp.vec3(body_inv_mass[bc])))
                    o = 2 * (v0 + h)
                    Gp = from_blocks6(Xp, -eye, Np, zero)
                    Gc = from_blocks6(Xc, eye, Nc, zero)
                    block_jac[o] = Gp
                    block_jac[o + 1] = Gc
                    block_move[o] = unit_moves(Wp, Gp, -1.0)
                    block_move[o + 1] = unit_moves(Wc, Gc, 1.0)
                # J W J^T by blocks within the envelope (every angle row in; the factorization masks the ones out)
                for h in range(nh):
                    jh = h0 + hinge_order[h]
                    oh = 2 * (v0 + h)
                    for g in range(block_first[h], h + 1):
                        jg = h0 + hinge_order[g]
                        og = 2 * (v0 + g)
                        A = wp.spatial_matrix()
                        for sh in range(2):
                            bh = hinge_parent[jh]
                            sign = -1.0
                            if sh == 1:
                                bh = hinge_child[jh]
                                sign = 1.0
                            for sg in range(2):
                                bg = hinge_parent[jg]
                                if sg == 1:
                                    bg = hinge_child[jg]
                                if bh == bg:
                                    A = add_jac_times_moves(A, block_jac[oh + sh], sign, block_move[og + sg], g == h)
                        if g == h:
                            A = mirror_lower(A)
                        block_matrix[m0 + h * nh + g] = A
            # the first guess (iteration 0): the last step's hinge-point and axis multipliers, moved as the
            # corrections below, unless an angle row ended that step active in the copy (an end stop, a servo: the
            # rows' set may change, and the equality rows' multipliers carried part of its push) or one is not
            # finite (a copy that failed)
            if it == 0:
                warm = float(1.0)
                for h in range(nh):
                    lam = hinge_multiplier_start[h0 + h]
                    if lam[5] != 0.0 or not wp.isfinite(wp.dot(lam, lam)):
                        warm = 0.0
                for h in range(nh):
                    j = h0 + hinge_order[h]
                    lam = warm * hinge_multiplier_start[j]
                    lam[5] = 0.0
                    hinge_multiplier[j] = lam
                    o = 2 * (v0 + h)
                    bp = hinge_parent[j]
                    add_moves(block_move[o], block_move[o + 1], lam, bp, hinge_child[j], body_dx, body_dphi)

            # each body's iterate (the start turned and moved by the corrections so far: its centre of mass and
            # rotation), once for its hinges and the final poses
            for k in range(bodies_per_copy):
                b = b0 + k
                q = turned(wp.transform_get_rotation(body_q_prev[b]), step_turn(body_qd[b], body_dphi[b], dt))
                body_iterate[b + i0] = wp.transform(com_of(body_q[b], body_com[b]) + body_dx[b], q)
            # the residuals at the iterate; the largest, hinge-point gaps relative to 1 + their distance from the
            # origin (float32 rounds them so)
            worst = float(0.0)
            for h in range(nh):
                j = h0 + hinge_order[h]
                bp = hinge_parent[j]
                bc = hinge_child[j]
                cp = body_com[bp]
                cc = body_com[bc]
                qp = wp.transform_get_rotation(body_iterate[bp + i0])
                qc = wp.transform_get_rotation(body_iterate[bc + i0])
                xp = wp.transform_get_translation(body_iterate[bp + i0])
                xc = wp.transform_get_translation(body_iterate[bc + i0])
                Pp = xp + wp.quat_rotate(qp, wp.transform_get_translation(hinge_X_p[j]) - cp)
                Pc = xc + wp.quat_rotate(qc, wp.transform_get_translation(hinge_X_c[j]) - cc)
                d = Pc - Pp
                fp = wp.transform_get_rotation(hinge_X_p[j])
                fc = wp.transform_get_rotation(hinge_X_c[j])
                axis = hinge_axis[j]
                cr = wp.cross(wp.quat_rotate(qc * fc, axis), wp.quat_rotate(qp * fp, axis))
                Np = block_axes[v0 + h]
                r3 = -(Np[0, 0] * cr[0] + Np[0, 1] * cr[1] + Np[0, 2] * cr[2])
                r4 = -(Np[1, 0] * cr[0] + Np[1, 1] * cr[1] + Np[1, 2] * cr[2])
                # theta / 2's sine and cosine up to one positive factor, the cosine made >= 0 (the same rotation):
                # theta < lower where sin(theta / 2 - lower / 2) < 0, so the angle itself (an atan2) is taken
                # only for an active angle row
                s_half, c_half = hinge_half_angle(qp, qc, fp, fc, axis)
                hs = s_half
                hc = c_half
                if hc < 0.0:
                    hs = -hs
                    hc = -hc
                half = hinge_limit_half[j]
                below = hs * half[0] - hc * half[1] < 0.0
                above = hs * half[2] - hc * half[3] > 0.0
                hard = hinge_limit_ke[j] == 0.0
                kind = ANGLE_NONE
                rhs = float(0.0)
                theta = float(0.0)
                lam_limit = hinge_limit_lambda[j]
                # a limit row where the limit is violated or its summed multiplier still pushes (then an equality:
                # it may pull the hinge back to the limit as long as the sum keeps pushing)
                if hard and (lam_limit > 0.0 or (lam_limit == 0.0 and below)):
                    kind = ANGLE_LOWER
                    theta = angle_of_half(s_half, c_half)
                    rhs = hinge_lower[j] - theta
                elif hard and (lam_limit < 0.0 or above):
                    kind = ANGLE_UPPER
                    theta = angle_of_half(s_half, c_half)
                    rhs = hinge_upper[j] - theta
                elif hinge_servo_ke[j] > 0.0:
                    kind = ANGLE_SERVO
                    theta = angle_of_half(s_half, c_half)
                    target = wp.clamp(hinge_target[j], hinge_lower[j], hinge_upper[j])
                    alpha = 1.0 / (hinge_servo_ke[j] * dt * dt)
                    rhs = target - theta - alpha * hinge_lambda[j]
                hinge_kind[j] = kind
                block_rhs[v0 + h] = wp.spatial_vector(-d[0], -d[1], -d[2], r3, r4, rhs)
                scale = 1.0 + wp.max(wp.abs(Pp[0]), wp.max(wp.abs(Pp[1]), wp.abs(Pp[2])))
                worst = wp.max(worst, wp.length(d) / scale)
                # the angle row's relative to 1 + |theta| (its rounding: 1.2e-7 rad at a 90-degree limit)
                worst = wp.max(worst, wp.abs(rhs) / (1.0 + wp.abs(theta)))
                worst = wp.max(worst, wp.max(wp.abs(r3), wp.abs(r4)))
            worst_before = worst_last
            worst_last = worst
            if worst <= newton_tolerance or it == newton_iterations or stop:
                break

            # solve; a limit row whose multiplier summed over the step would pull is dropped (released where it
            # pushed before: its sum taken back) and the system solved again
            for _attempt in range(nh + 1):
                first_changed = nh
                for hh in range(nh):
                    h = nh - 1 - hh
                    j = h0 + hinge_order[h]
                    if matrix_kind(hinge_kind[j]) != hinge_factored[j]:
                        first_changed = h
                if first_changed < nh:
                    # block Cholesky within the envelope, block row by block row; a block row depends only on the
                    # ones above it, so those above the first hinge whose angle row changed are kept
                    for h in range(first_changed, nh):
                        jh = h0 + hinge_order[h]
                        mh = matrix_kind(hinge_kind[jh])
                        fh = block_first[h]
                        for g in range(fh, h + 1):
                            mg = matrix_kind(hinge_kind[h0 + hinge_order[g]])
                            S = masked_block(block_matrix[m0 + h * nh + g], mh != 0, mg != 0)
                            if g == h:
                                if mh == 0:  # an identity row
                                    S[5, 5] = 1.0
                                elif mh == 2:  # the servo's compliance
                                    S[5, 5] = S[5, 5] + 1.0 / (hinge_servo_ke[jh] * dt * dt)
                            for k in range(wp.max(fh, block_first[g]), g):
                                if g < h:
                                    S = S - mul6_nt(block_factor[m0 + h * nh + k], block_factor[m0 + g * nh + k])
                                else:  # the diagonal block: its lower triangle, all the factor reads
                                    F = block_factor[m0 + h * nh + k]
                                    S = S - mul6_nt_tril(F, F)
                            if g < h:
                                block_factor[m0 + h * nh + g] = mul6_nt_lower(S, block_factor_inv[v0 + g])
                            else:
                                L = cholesky6(S)
                                block_factor[m0 + h * nh + h] = L
                                block_factor_inv[v0 + h] = lower_inverse6(L)
                    for h in range(nh):
                        hinge_factored[h0 + h] = matrix_kind(hinge_kind[h0 + h])
                # L y = rhs, then L^T x = y (in place, block column by block column); an identity row's rhs is
                # its move (0, or a released limit's summed multiplier taken back)
                for h in range(nh):
                    y = block_rhs[v0 + h]
                    for g in range(block_first[h], h):
                        y = y - matvec6(block_factor[m0 + h * nh + g], block_sol[v0 + g])
                    block_sol[v0 + h] = matvec6_lower(block_factor_inv[v0 + h], y)
                for hh in range(nh):
                    h = nh - 1 - hh
                    x = matvec6_t_lower(block_factor_inv[v0 + h], block_sol[v0 + h])
                    block_sol[v0 + h] = x
                    for g in range(block_first[h], h):
                        block_sol[v0 + g] = block_sol[v0 + g] - matvec6_t(block_factor[m0 + h * nh + g], x)
                # one at a time, the one that would pull most (all at once cycled between two sets of active
                # limits where a frog hit several at once)
                pull = float(0.0)
                h = int(-1)
                for hh in range(nh):
                    kind = hinge_kind[h0 + hinge_order[hh]]
                    total = hinge_limit_lambda[h0 + hinge_order[hh]] + block_sol[v0 + hh][5]
                    if (kind == ANGLE_LOWER and -total > pull) or (kind == ANGLE_UPPER and total > pull):
                        pull = wp.abs(total)
                        h = hh
                dropped = int(h >= 0)
                if h >= 0:
                    j = h0 + hinge_order[h]
                    lam_limit = hinge_limit_lambda[j]
                    own = block_rhs[v0 + h]
                    if lam_limit == 0.0:
                        hinge_kind[j] = ANGLE_NONE
                        own[5] = 0.0
                        block_rhs[v0 + h] = own
                    else:  # the others solved for the move of taking the sum back: rhs_o -= A_or (-lam)
                        hinge_kind[j] = ANGLE_RELEASE
                        own[5] = -lam_limit
                        block_rhs[v0 + h] = own
                        for g in range(nh):
                            lo = wp.min(g, h)
                            hi = wp.max(g, h)
                            if lo >= block_first[hi]:  # within the envelope (zero there where nothing shared)
                                A = block_matrix[m0 + hi * nh + lo]
                                on = matrix_kind(hinge_kind[h0 + hinge_order[g]]) != 0
                                rg = block_rhs[v0 + g]
                                for k in range(6):
                                    if k < 5 or on:
                                        a_or = A[k, 5]
                                        if g < h:
                                            a_or = A[5, k]
                                        rg[k] = rg[k] + a_or * lam_limit
                                block_rhs[v0 + g] = rg
                if dropped == 0:
                    break

            # the corrections: W J^T dlambda on both bodies of each hinge
            for h in range(nh):
                j = h0 + hinge_order[h]
                bp = hinge_parent[j]
                bc = hinge_child[j]
                lam = block_sol[v0 + h]
                kind = hinge_kind[j]
                if kind == ANGLE_NONE:
                    lam[5] = 0.0
                o = 2 * (v0 + h)
                add_moves(block_move[o], block_move[o + 1], lam, bp, bc, body_dx, body_dphi)
                # summed over the step; the sixth entry 1 once the angle row has been active in it
                summed = hinge_multiplier[j] + lam
                active = wp.where(kind == ANGLE_NONE or kind == ANGLE_RELEASE, 0.0, 1.0)
                summed[5] = wp.max(hinge_multiplier[j][5], active)
                hinge_multiplier[j] = summed
                if kind == ANGLE_SERVO:
                    hinge_lambda[j] = hinge_lambda[j] + lam[5]
                elif kind == ANGLE_LOWER or kind == ANGLE_UPPER:
                    hinge_limit_lambda[j] = hinge_limit_lambda[j] + lam[5]
                elif kind == ANGLE_RELEASE:
                    hinge_limit_lambda[j] = 0.0

        # the poses (the last iterate, whose residuals ended the iterations) and the XPBD velocity update, as the
        # Gauss-Seidel projection's
        for k in range(bodies_per_copy):
            b = b0 + k
            xb = wp.transform_get_translation(body_iterate[b + i0])
            q = wp.transform_get_rotation(body_iterate[b + i0])
            body_q[b] = wp.transform(xb - wp.quat_rotate(q, body_com[b]), q)
            store_projected_twist(b, dt, body_dx, body_dphi, body_qd_start, body_qd, body_qd_prev, body_qd_last)

    key = "solve_hinges_direct" + ("_mass6" if mass6 else ("_added_mass" if added_mass else ""))
    return wp.Kernel(solve_hinges_direct, key=key + ("_masked" if masked else ""), module=module)


#: The direct projection with scalar inverse masses (``body_eff_inv_mass`` and ``body_inv_mass_w`` unread) and, for
#: a model with added mass, with the 3x3 effective inverse masses turned into the world frame at the step's start
#: (``body_inv_inertia`` then holds ``(I + D)^-1``, ``body_inv_mass`` is unread), as ``solve_hinges_added_mass``.
solve_hinges_direct = _direct_solver(False)
solve_hinges_direct_added_mass = _direct_solver(True)
#: The direct projection with each body's world-frame 6x6 inverse mass ``body_inv_mass6`` (implicit drag:
#: ``(M - dt J / 2)^-1``, added mass included; the scalar and 3x3 masses unread, ``body_inv_inertia_w`` unwritten).
solve_hinges_direct_mass6 = _direct_solver(False, True)
