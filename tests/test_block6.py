"""The 6x6 register algebra (``kernels/block6.py``) against numpy, and ``physics.backend.Replay`` against Warp's own
replay of the same recorded launches."""

from __future__ import annotations

import numpy as np
import warp as wp
from warp_animats.kernels import block6

from warp_animats.physics.backend import HostCall, Replay
from warp_animats.rollout import Evaluator
from warp_animats.scene import load_scene


@wp.kernel
def _apply(
    K: wp.array(dtype=wp.spatial_matrix),
    B: wp.array(dtype=wp.spatial_matrix),
    x: wp.array(dtype=wp.spatial_vector),
    # outputs
    chol: wp.array(dtype=wp.spatial_matrix),
    inv_l: wp.array(dtype=wp.spatial_matrix),
    prod: wp.array(dtype=wp.spatial_matrix),
    prod_nt: wp.array(dtype=wp.spatial_matrix),
    blocks: wp.array(dtype=wp.spatial_matrix),
    solved: wp.array(dtype=wp.spatial_vector),
    mv: wp.array(dtype=wp.spatial_vector),
    mvt: wp.array(dtype=wp.spatial_vector),
):
    i = wp.tid()
    L = block6.cholesky6(K[i])
    chol[i] = L
    inv_l[i] = block6.lower_inverse6(L)
    prod[i] = block6.mul6(K[i], B[i])
    prod_nt[i] = block6.mul6_nt(K[i], B[i])
    a11, a12, a21, a22 = block6.blocks6(B[i])
    blocks[i] = block6.from_blocks6(a22, a21, a12, a11)
    solved[i] = block6.cho_solve6(L, x[i])
    mv[i] = block6.matvec6(B[i], x[i])
    mvt[i] = block6.matvec6_t(B[i], x[i])


def test_the_6x6_helpers_agree_with_numpy():
    rng = np.random.default_rng(0)
    n = 64
    a = rng.normal(size=(n, 6, 6))
    K = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(6)  # symmetric positive definite, condition ~1e2-1e3
    B = rng.normal(size=(n, 6, 6))
    x = rng.normal(size=(n, 6))
    arrays = [wp.array(v.astype(np.float32), dtype=t) for v, t in
              ((K, wp.spatial_matrix), (B, wp.spatial_matrix), (x, wp.spatial_vector))]
    outs = [wp.zeros(n, dtype=wp.spatial_matrix) for _ in range(5)]
    outs += [wp.zeros(n, dtype=wp.spatial_vector) for _ in range(3)]
    wp.launch(_apply, dim=n, inputs=arrays, outputs=outs, device="cpu")
    chol, inv_l, prod, prod_nt, blocks, solved, mv, mvt = (o.numpy().astype(np.float64) for o in outs)
    Kf, Bf, xf = (v.astype(np.float32).astype(np.float64) for v in (K, B, x))
    # float32 arithmetic on entries of order 1-10: 1e-4 relative to the largest entry covers the conditioning
    tol = 1e-4
    np.testing.assert_allclose(chol, np.linalg.cholesky(Kf), atol=tol * np.abs(chol).max())
    assert np.all(np.triu(chol, 1) == 0.0) and np.all(np.triu(inv_l, 1) == 0.0)
    np.testing.assert_allclose(inv_l @ chol, np.broadcast_to(np.eye(6), (n, 6, 6)), atol=tol)
    np.testing.assert_allclose(prod, Kf @ Bf, atol=tol * np.abs(Kf @ Bf).max())
    np.testing.assert_allclose(prod_nt, Kf @ Bf.transpose(0, 2, 1), atol=tol * np.abs(Kf @ Bf).max())
    swapped = np.block([[Bf[:, 3:, 3:], Bf[:, 3:, :3]], [Bf[:, :3, 3:], Bf[:, :3, :3]]])
    assert np.array_equal(blocks, swapped)
    ref = np.linalg.solve(Kf, xf[..., None])[..., 0]
    np.testing.assert_allclose(solved, ref, atol=1e-3 * np.abs(ref).max())  # K^-1 amplifies rounding by cond(K)
    np.testing.assert_allclose(mv, (Bf @ xf[..., None])[..., 0], atol=tol * 10)
    np.testing.assert_allclose(mvt, (Bf.transpose(0, 2, 1) @ xf[..., None])[..., 0], atol=tol * 10)


@wp.kernel
def _apply_triangular(
    K: wp.array(dtype=wp.spatial_matrix),
    B: wp.array(dtype=wp.spatial_matrix),
    x: wp.array(dtype=wp.spatial_vector),
    # outputs
    k_inv: wp.array(dtype=wp.spatial_matrix),
    nt_lower: wp.array(dtype=wp.spatial_matrix),
    nt_full: wp.array(dtype=wp.spatial_matrix),
    tril: wp.array(dtype=wp.spatial_matrix),
    mv: wp.array(dtype=wp.spatial_vector),
    mv_full: wp.array(dtype=wp.spatial_vector),
    mvt: wp.array(dtype=wp.spatial_vector),
    mvt_full: wp.array(dtype=wp.spatial_vector),
):
    i = wp.tid()
    L_inv = block6.lower_inverse6(block6.cholesky6(K[i]))
    k_inv[i] = block6.spd_inverse6(K[i])
    nt_lower[i] = block6.mul6_nt_lower(B[i], L_inv)
    nt_full[i] = block6.mul6_nt(B[i], L_inv)
    tril[i] = block6.mul6_nt_tril(B[i], K[i])
    mv[i] = block6.matvec6_lower(L_inv, x[i])
    mv_full[i] = block6.matvec6(L_inv, x[i])
    mvt[i] = block6.matvec6_t_lower(L_inv, x[i])
    mvt_full[i] = block6.matvec6_t(L_inv, x[i])


def test_the_triangular_helpers_are_the_full_ones_without_the_zeros_terms():
    """``spd_inverse6`` is ``K^-1`` (symmetric as rounded); the products that skip a lower triangular factor's
    zeros give the full products bit for bit; ``mul6_nt_tril`` is the lower triangle of ``mul6_nt``."""
    rng = np.random.default_rng(1)
    n = 64
    a = rng.normal(size=(n, 6, 6))
    K = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(6)
    B = rng.normal(size=(n, 6, 6))
    x = rng.normal(size=(n, 6))
    arrays = [wp.array(v.astype(np.float32), dtype=t) for v, t in
              ((K, wp.spatial_matrix), (B, wp.spatial_matrix), (x, wp.spatial_vector))]
    outs = [wp.zeros(n, dtype=wp.spatial_matrix) for _ in range(4)]
    outs += [wp.zeros(n, dtype=wp.spatial_vector) for _ in range(4)]
    wp.launch(_apply_triangular, dim=n, inputs=arrays, outputs=outs, device="cpu")
    k_inv, nt_lower, nt_full, tril, mv, mv_full, mvt, mvt_full = (o.numpy().astype(np.float64) for o in outs)
    Kf, Bf = (v.astype(np.float32).astype(np.float64) for v in (K, B))
    ref = np.linalg.inv(Kf)
    np.testing.assert_allclose(k_inv, ref, atol=1e-3 * np.abs(ref).max())  # K^-1 amplifies rounding by cond(K)
    assert np.array_equal(k_inv, k_inv.transpose(0, 2, 1))
    assert np.array_equal(nt_lower, nt_full)
    assert np.array_equal(mv, mv_full) and np.array_equal(mvt, mvt_full)
    full = Bf @ Kf.transpose(0, 2, 1)
    np.testing.assert_allclose(np.tril(tril), np.tril(full), atol=1e-4 * np.abs(full).max())
    assert np.all(np.triu(tril, 1) == 0.0)


@wp.kernel
def _apply_rotated(R: wp.array(dtype=wp.mat33), K: wp.array(dtype=wp.spatial_matrix),
                   out: wp.array(dtype=wp.spatial_matrix)):
    i = wp.tid()
    out[i] = block6.rotated_sym6(R[i], K[i])


def test_rotated_sym6_is_the_congruence_by_the_block_rotation():
    """``rotated_sym6(R, A) = diag(R, R) A diag(R, R)^T`` for a symmetric ``A``, symmetric as rounded."""
    rng = np.random.default_rng(2)
    n = 64
    a = rng.normal(size=(n, 6, 6))
    K = (a @ a.transpose(0, 2, 1)).astype(np.float32)
    R = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0].astype(np.float32)
    out = wp.zeros(n, dtype=wp.spatial_matrix)
    wp.launch(_apply_rotated, dim=n, inputs=[wp.array(R, dtype=wp.mat33), wp.array(K, dtype=wp.spatial_matrix)],
              outputs=[out], device="cpu")
    got = out.numpy().astype(np.float64)
    R6 = np.zeros((n, 6, 6))
    R6[:, :3, :3] = R6[:, 3:, 3:] = R
    ref = R6 @ K.astype(np.float64) @ R6.transpose(0, 2, 1)
    # two float32 sums of three products each, on entries of order 1-10
    np.testing.assert_allclose(got, ref, atol=1e-5 * np.abs(ref).max())
    assert np.array_equal(got, got.transpose(0, 2, 1))


def test_replay_gives_warps_own_replay_bit_for_bit():
    """Ten physics steps of the muscle fish (water with its Jacobian, implicit drag, muscles, the direct solve),
    replayed once through ``Launch.launch()`` and once through ``Replay`` from the same start."""
    scene = load_scene("plate_fish")
    ev = Evaluator(scene, capacity=3, device="cpu")
    w = ev.world
    genomes = np.random.default_rng(1).uniform(-1.0, 1.0, size=(3, ev.shape.genome_size))
    ev.evaluate(genomes, seed=0)  # a state mid-swim
    start = [a.numpy().copy() for a in (w.state.body_q, w.state.body_qd, w.state.body_qd_last, w.state.body_qd_prev)]
    calls = []
    launches = w.physics.record(w.state, w.next_state, w.control, scene.simulation.dt)
    launches += [HostCall(calls.append, 1)]
    results = []
    for replay in (lambda: [x.launch() for x in launches], Replay(launches).run):
        for a, v in zip((w.state.body_q, w.state.body_qd, w.state.body_qd_last, w.state.body_qd_prev), start):
            a.assign(v)
        for _ in range(10):
            replay()
        results.append(w.next_state.body_q.numpy().copy())
    assert calls == [1] * 20
    assert np.array_equal(results[0], results[1])
    assert not np.array_equal(results[0].reshape(-1, 7)[:, :3], start[0].reshape(-1, 7)[:, :3])
