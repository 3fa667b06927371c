"""Hinge constraints of each animat projected jointly (a direct solve), one thread per copy.

The opt-in alternative to :mod:`.articulation`'s Gauss-Seidel projection (``SolverConfig(solver="direct")``,
``[simulation] joint_solver = "direct"``), with its inputs and outputs. Per copy and physics step, chord-Newton
iterations on all the copy's hinge rows at once (per hinge: 3 rows hinge points coincide, 2 rows axes aligned, at
most 1 angle row: a hard limit where violated, an inequality whose multiplier never pulls, else the compliant servo
with XPBD compliance ``1 / (ke dt^2)``), each solving ``(J W J^T + alpha) dlambda = -C - alpha lambda`` exactly,
until every residual is at float32 rounding (``newton_tolerance``) or ``newton_iterations`` are done. ``J`` is the
step's start's (SHAKE), so the matrix is factored once a step (again when an angle row switches): a Cholesky factor
within each row's envelope, the hinges in :func:`elimination_order` (reverse Cuthill-McKee), which makes the fish's
chain and the frog's tree a band two hinges wide: linear in the hinges, as Baraff 1996. The velocity update is the
Gauss-Seidel one (``omega = omega_free + dphi / dt``, ``v = v_free + dx / dt``). Rationale and measurements:
``docs/design/throughput.md``, "A direct hinge solve".
"""

import warp as wp

from .articulation import com_of, inv_inertia_world, store_projected_twist, turned
from .joints import hinge_angle_of

#: Row slots per hinge: 3 hinge-point rows, 2 axis rows, 1 angle row (a limit or a servo, or an identity row).
ROWS_PER_HINGE = wp.constant(6)
#: Vectors stored per row: its Jacobian on the parent (linear, angular) and child (linear, angular), then the same
#: four multiplied by the bodies' inverse masses and inverse inertias (``W J^T``: the moves a unit multiplier makes).
ROW_VECS = wp.constant(8)

#: Angle-row kinds (``hinge_kind``): none; the lower or upper hard limit (compliance 0); the servo (compliance
#: ``1 / (ke dt^2)``); a limit released this iteration (its multiplier summed over the step would pull: the row is
#: out of the system and its summed multiplier taken back, the other rows solved for that move).
ANGLE_NONE = wp.constant(0)
ANGLE_LOWER = wp.constant(1)
ANGLE_UPPER = wp.constant(2)
ANGLE_SERVO = wp.constant(3)
ANGLE_RELEASE = wp.constant(4)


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
def row_active(r: int, hinge_kind: wp.array(dtype=wp.int32), hinge_order: wp.array(dtype=wp.int32), h0: int):
    """Whether row ``r`` of a copy (of the hinge in block ``r / 6``, its row ``r % 6``) is in the system: rows 0-4
    always, the angle row where its hinge has one."""
    return r % ROWS_PER_HINGE < 5 or matrix_kind(hinge_kind[h0 + hinge_order[r // ROWS_PER_HINGE]]) != 0


@wp.func
def row_first(r: int, active: bool, block_first: wp.array(dtype=wp.int32)):
    """The first column of row ``r``'s envelope (itself for a row that is off: an identity row)."""
    f = r
    if active:
        f = ROWS_PER_HINGE * block_first[r // ROWS_PER_HINGE]
    return f


@wp.func
def coupling(
    i: int,
    j: int,
    bpi: int,
    bci: int,
    bpj: int,
    bcj: int,
    row_vec: wp.array(dtype=wp.vec3),
    v0: int,
):
    """``(J W J^T)_ij``: the dot products of row ``i``'s Jacobian with row ``j``'s ``W J^T`` on each shared body."""
    a = float(0.0)
    oi = (v0 + i) * ROW_VECS
    oj = (v0 + j) * ROW_VECS
    if bpi == bpj:
        a = a + wp.dot(row_vec[oi + 0], row_vec[oj + 4]) + wp.dot(row_vec[oi + 1], row_vec[oj + 5])
    if bpi == bcj:
        a = a + wp.dot(row_vec[oi + 0], row_vec[oj + 6]) + wp.dot(row_vec[oi + 1], row_vec[oj + 7])
    if bci == bpj:
        a = a + wp.dot(row_vec[oi + 2], row_vec[oj + 4]) + wp.dot(row_vec[oi + 3], row_vec[oj + 5])
    if bci == bcj:
        a = a + wp.dot(row_vec[oi + 2], row_vec[oj + 6]) + wp.dot(row_vec[oi + 3], row_vec[oj + 7])
    return a


def _direct_solver(added_mass: bool, mass6: bool = False):
    """``solve_hinges_direct`` (scalar inverse masses), with ``added_mass`` ``solve_hinges_direct_added_mass``, with
    ``mass6`` ``solve_hinges_direct_mass6`` (each body's world-frame 6x6 inverse mass ``body_inv_mass6``)."""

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
        hinges_per_copy: int,
        bodies_per_copy: int,
        newton_iterations: int,
        newton_tolerance: float,
        dt: float,
        # outputs
        hinge_lambda: wp.array(dtype=float),
        hinge_limit_lambda: wp.array(dtype=float),
        hinge_kind: wp.array(dtype=wp.int32),
        hinge_factored: wp.array(dtype=wp.int32),
        row_vec: wp.array(dtype=wp.vec3),
        row_rhs: wp.array(dtype=float),
        row_sol: wp.array(dtype=float),
        chol: wp.array(dtype=float),
        body_dx: wp.array(dtype=wp.vec3),
        body_dphi: wp.array(dtype=wp.vec3),
        body_inv_inertia_w: wp.array(dtype=wp.mat33),
        body_inv_mass_w: wp.array(dtype=wp.mat33),
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_prev: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
    ):
        n = wp.tid()
        nh = hinges_per_copy
        h0 = n * nh
        b0 = n * bodies_per_copy
        nr = ROWS_PER_HINGE * nh
        v0 = n * nr  # the copy's first row
        m0 = n * nr * nr  # its scratch matrix, row-major

        for k in range(bodies_per_copy):
            b = b0 + k
            body_dx[b] = wp.vec3(0.0)
            body_dphi[b] = wp.vec3(0.0)
            q0 = wp.transform_get_rotation(body_q_prev[b])
            if wp.static(not mass6):
                body_inv_inertia_w[b] = inv_inertia_world(q0, body_inv_inertia[b])
            if wp.static(added_mass and not mass6):
                body_inv_mass_w[b] = inv_inertia_world(q0, body_eff_inv_mass[b])

        # the rows' Jacobians at the step's start
        for h in range(nh):
            j = h0 + hinge_order[h]
            bp = hinge_parent[j]
            bc = hinge_child[j]
            hinge_lambda[j] = 0.0
            hinge_limit_lambda[j] = 0.0
            hinge_factored[j] = -1  # nothing factored yet
            q0p = wp.transform_get_rotation(body_q_prev[bp])
            q0c = wp.transform_get_rotation(body_q_prev[bc])
            rp = wp.quat_rotate(q0p, wp.transform_get_translation(hinge_X_p[j]) - body_com[bp])
            rc = wp.quat_rotate(q0c, wp.transform_get_translation(hinge_X_c[j]) - body_com[bc])
            a0 = wp.quat_rotate(q0p * wp.transform_get_rotation(hinge_X_p[j]), hinge_axis[j])
            n1 = normal_to(a0)
            n2 = wp.cross(a0, n1)
            Ip = wp.mat33(0.0)
            Ic = wp.mat33(0.0)
            Wp = wp.spatial_matrix()
            Wc = wp.spatial_matrix()
            if wp.static(mass6):
                Wp = body_inv_mass6[bp]
                Wc = body_inv_mass6[bc]
            else:
                Ip = body_inv_inertia_w[bp]
                Ic = body_inv_inertia_w[bc]
            for k in range(ROWS_PER_HINGE):
                lp = wp.vec3(0.0)
                ap = wp.vec3(0.0)
                lc = wp.vec3(0.0)
                ac = wp.vec3(0.0)
                if k < 3:  # hinge points: C = P_c - P_p along world axis k; dP = dx + dphi x r
                    e = wp.vec3(0.0)
                    e[k] = 1.0
                    lp = -e
                    ap = -wp.cross(rp, e)
                    lc = e
                    ac = wp.cross(rc, e)
                elif k < 5:  # axes: C = n . (a_c x a_p), n normal to the axis; dC = n . (dphi_p - dphi_c)
                    nk = n1
                    if k == 4:
                        nk = n2
                    ap = nk
                    ac = -nk
                else:  # the angle: dtheta = a . (dphi_c - dphi_p)
                    ap = -a0
                    ac = a0
                o = (v0 + h * ROWS_PER_HINGE + k) * ROW_VECS
                row_vec[o + 0] = lp
                row_vec[o + 1] = ap
                row_vec[o + 2] = lc
                row_vec[o + 3] = ac
                if wp.static(mass6):  # (angular, linear) moves of a unit multiplier: W (J_a, J_l)
                    mp = Wp * wp.spatial_vector(ap, lp)
                    mc = Wc * wp.spatial_vector(ac, lc)
                    row_vec[o + 4] = wp.spatial_bottom(mp)
                    row_vec[o + 5] = wp.spatial_top(mp)
                    row_vec[o + 6] = wp.spatial_bottom(mc)
                    row_vec[o + 7] = wp.spatial_top(mc)
                else:
                    if wp.static(added_mass):
                        row_vec[o + 4] = body_inv_mass_w[bp] * lp
                        row_vec[o + 6] = body_inv_mass_w[bc] * lc
                    else:
                        row_vec[o + 4] = body_inv_mass[bp] * lp
                        row_vec[o + 6] = body_inv_mass[bc] * lc
                    row_vec[o + 5] = Ip * ap
                    row_vec[o + 7] = Ic * ac

        for it in range(newton_iterations + 1):
            # the residuals at the current iterate (the start turned and moved by the corrections so far); the
            # largest, hinge-point gaps relative to 1 + their distance from the origin (float32 rounds them so)
            worst = float(0.0)
            for h in range(nh):
                j = h0 + hinge_order[h]
                bp = hinge_parent[j]
                bc = hinge_child[j]
                cp = body_com[bp]
                cc = body_com[bc]
                qp = turned(
                    wp.transform_get_rotation(body_q_prev[bp]), wp.spatial_top(body_qd[bp]) * dt + body_dphi[bp]
                )
                qc = turned(
                    wp.transform_get_rotation(body_q_prev[bc]), wp.spatial_top(body_qd[bc]) * dt + body_dphi[bc]
                )
                xp = com_of(body_q[bp], cp) + body_dx[bp]
                xc = com_of(body_q[bc], cc) + body_dx[bc]
                Pp = xp + wp.quat_rotate(qp, wp.transform_get_translation(hinge_X_p[j]) - cp)
                Pc = xc + wp.quat_rotate(qc, wp.transform_get_translation(hinge_X_c[j]) - cc)
                d = Pc - Pp
                r = v0 + h * ROWS_PER_HINGE
                row_rhs[r + 0] = -d[0]
                row_rhs[r + 1] = -d[1]
                row_rhs[r + 2] = -d[2]
                fp = wp.transform_get_rotation(hinge_X_p[j])
                fc = wp.transform_get_rotation(hinge_X_c[j])
                axis = hinge_axis[j]
                cr = wp.cross(wp.quat_rotate(qc * fc, axis), wp.quat_rotate(qp * fp, axis))
                row_rhs[r + 3] = -wp.dot(row_vec[(r + 3) * ROW_VECS + 1], cr)
                row_rhs[r + 4] = -wp.dot(row_vec[(r + 4) * ROW_VECS + 1], cr)
                theta = hinge_angle_of(qp, qc, fp, fc, axis)
                hard = hinge_limit_ke[j] == 0.0
                kind = ANGLE_NONE
                rhs = float(0.0)
                lam_limit = hinge_limit_lambda[j]
                # a limit row where the limit is violated or its summed multiplier still pushes (then an equality:
                # it may pull the hinge back to the limit as long as the sum keeps pushing)
                if hard and (lam_limit > 0.0 or (lam_limit == 0.0 and theta < hinge_lower[j])):
                    kind = ANGLE_LOWER
                    rhs = hinge_lower[j] - theta
                elif hard and (lam_limit < 0.0 or theta > hinge_upper[j]):
                    kind = ANGLE_UPPER
                    rhs = hinge_upper[j] - theta
                elif hinge_servo_ke[j] > 0.0:
                    kind = ANGLE_SERVO
                    target = wp.clamp(hinge_target[j], hinge_lower[j], hinge_upper[j])
                    alpha = 1.0 / (hinge_servo_ke[j] * dt * dt)
                    rhs = target - theta - alpha * hinge_lambda[j]
                hinge_kind[j] = kind
                row_rhs[r + 5] = rhs
                scale = 1.0 + wp.max(wp.abs(Pp[0]), wp.max(wp.abs(Pp[1]), wp.abs(Pp[2])))
                worst = wp.max(worst, wp.length(d) / scale)
                # the angle row's relative to 1 + |theta| (its rounding: 1.2e-7 rad at a 90-degree limit)
                worst = wp.max(worst, wp.abs(rhs) / (1.0 + wp.abs(theta)))
                worst = wp.max(worst, wp.max(wp.abs(row_rhs[r + 3]), wp.abs(row_rhs[r + 4])))
            if worst <= newton_tolerance or it == newton_iterations:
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
                    # up-looking Cholesky, assembled row by row within the envelope; a row depends only on the rows
                    # above it, so the rows above the first hinge whose angle row changed are kept
                    for i in range(first_changed * ROWS_PER_HINGE, nr):
                        ji = h0 + hinge_order[i // ROWS_PER_HINGE]
                        act_i = row_active(i, hinge_kind, hinge_order, h0)
                        fi = row_first(i, act_i, block_first)
                        bpi = hinge_parent[ji]
                        bci = hinge_child[ji]
                        for jc in range(fi, i + 1):
                            jj = h0 + hinge_order[jc // ROWS_PER_HINGE]
                            act_j = row_active(jc, hinge_kind, hinge_order, h0)
                            fj = row_first(jc, act_j, block_first)
                            s = float(0.0)
                            if act_i and act_j:
                                s = coupling(i, jc, bpi, bci, hinge_parent[jj], hinge_child[jj], row_vec, v0)
                                if i == jc and i % ROWS_PER_HINGE == 5 and matrix_kind(hinge_kind[ji]) == 2:
                                    s = s + 1.0 / (hinge_servo_ke[ji] * dt * dt)
                            elif i == jc:
                                s = 1.0
                            for k in range(wp.max(fi, fj), jc):
                                s = s - chol[m0 + i * nr + k] * chol[m0 + jc * nr + k]
                            if i == jc:
                                chol[m0 + i * nr + i] = wp.sqrt(wp.max(s, 1.0e-30))
                            else:
                                chol[m0 + i * nr + jc] = s / chol[m0 + jc * nr + jc]
                    for h in range(nh):
                        hinge_factored[h0 + h] = matrix_kind(hinge_kind[h0 + h])
                # L y = rhs, then L^T x = y (in place, column by column); an identity row's rhs is its move (0, or
                # a released limit's summed multiplier taken back)
                for i in range(nr):
                    act_i = row_active(i, hinge_kind, hinge_order, h0)
                    fi = row_first(i, act_i, block_first)
                    s = row_rhs[v0 + i]
                    for k in range(fi, i):
                        s = s - chol[m0 + i * nr + k] * row_sol[v0 + k]
                    row_sol[v0 + i] = s / chol[m0 + i * nr + i]
                for ii in range(nr):
                    i = nr - 1 - ii
                    act_i = row_active(i, hinge_kind, hinge_order, h0)
                    fi = row_first(i, act_i, block_first)
                    x = row_sol[v0 + i] / chol[m0 + i * nr + i]
                    row_sol[v0 + i] = x
                    for k in range(fi, i):
                        row_sol[v0 + k] = row_sol[v0 + k] - chol[m0 + i * nr + k] * x
                dropped = int(0)
                for h in range(nh):
                    j = h0 + hinge_order[h]
                    r = h * ROWS_PER_HINGE + 5
                    kind = hinge_kind[j]
                    total = hinge_limit_lambda[j] + row_sol[v0 + r]
                    if (kind == ANGLE_LOWER and total < 0.0) or (kind == ANGLE_UPPER and total > 0.0):
                        dropped = 1
                        lam_limit = hinge_limit_lambda[j]
                        if lam_limit == 0.0:
                            hinge_kind[j] = ANGLE_NONE
                            row_rhs[v0 + r] = 0.0
                        else:  # the others solved for the move of taking the sum back: rhs_o -= A_or (-lam)
                            hinge_kind[j] = ANGLE_RELEASE
                            row_rhs[v0 + r] = -lam_limit
                            bpr = hinge_parent[j]
                            bcr = hinge_child[j]
                            for o in range(nr):
                                if o != r and row_active(o, hinge_kind, hinge_order, h0):
                                    ho = h0 + hinge_order[o // ROWS_PER_HINGE]
                                    a_or = coupling(o, r, hinge_parent[ho], hinge_child[ho], bpr, bcr, row_vec, v0)
                                    row_rhs[v0 + o] = row_rhs[v0 + o] + a_or * lam_limit
                if dropped == 0:
                    break

            # the corrections: W J^T dlambda on both bodies of each row
            for h in range(nh):
                j = h0 + hinge_order[h]
                bp = hinge_parent[j]
                bc = hinge_child[j]
                dxp = wp.vec3(0.0)
                dpp = wp.vec3(0.0)
                dxc = wp.vec3(0.0)
                dpc = wp.vec3(0.0)
                for k in range(ROWS_PER_HINGE):
                    r = v0 + h * ROWS_PER_HINGE + k
                    if k < 5 or hinge_kind[j] != ANGLE_NONE:
                        lam = row_sol[r]
                        o = r * ROW_VECS
                        dxp = dxp + lam * row_vec[o + 4]
                        dpp = dpp + lam * row_vec[o + 5]
                        dxc = dxc + lam * row_vec[o + 6]
                        dpc = dpc + lam * row_vec[o + 7]
                kind = hinge_kind[j]
                if kind == ANGLE_SERVO:
                    hinge_lambda[j] = hinge_lambda[j] + row_sol[v0 + h * ROWS_PER_HINGE + 5]
                elif kind == ANGLE_LOWER or kind == ANGLE_UPPER:
                    hinge_limit_lambda[j] = hinge_limit_lambda[j] + row_sol[v0 + h * ROWS_PER_HINGE + 5]
                elif kind == ANGLE_RELEASE:
                    hinge_limit_lambda[j] = 0.0
                body_dx[bp] = body_dx[bp] + dxp
                body_dphi[bp] = body_dphi[bp] + dpp
                body_dx[bc] = body_dx[bc] + dxc
                body_dphi[bc] = body_dphi[bc] + dpc

        # the poses and the XPBD velocity update, as the Gauss-Seidel projection's
        for k in range(bodies_per_copy):
            b = b0 + k
            com = body_com[b]
            q = turned(wp.transform_get_rotation(body_q_prev[b]), wp.spatial_top(body_qd[b]) * dt + body_dphi[b])
            xb = com_of(body_q[b], com) + body_dx[b]
            body_q[b] = wp.transform(xb - wp.quat_rotate(q, com), q)
            store_projected_twist(b, dt, body_dx, body_dphi, body_qd_start, body_qd, body_qd_prev, body_qd_last)

    key = "solve_hinges_direct" + ("_mass6" if mass6 else ("_added_mass" if added_mass else ""))
    return wp.Kernel(solve_hinges_direct, key=key)


#: The direct projection with scalar inverse masses (``body_eff_inv_mass`` and ``body_inv_mass_w`` unread) and, for
#: a model with added mass, with the 3x3 effective inverse masses turned into the world frame at the step's start
#: (``body_inv_inertia`` then holds ``(I + D)^-1``, ``body_inv_mass`` is unread), as ``solve_hinges_added_mass``.
solve_hinges_direct = _direct_solver(False)
solve_hinges_direct_added_mass = _direct_solver(True)
#: The direct projection with each body's world-frame 6x6 inverse mass ``body_inv_mass6`` (implicit drag:
#: ``(M - dt J / 2)^-1``, added mass included; the scalar and 3x3 masses unread, ``body_inv_inertia_w`` unwritten).
solve_hinges_direct_mass6 = _direct_solver(False, True)
