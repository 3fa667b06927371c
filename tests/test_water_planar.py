"""The water's fast path (``kernels/water_planar.py``: a wholly wet body, pressure drag alone, with its Jacobian):
the same wrench as the exact rule's per-triangle integrals and the same Jacobian as the general path, over several
bodies and copies read from one copy's triangles; the general path where the fast one does not apply."""

import numpy as np
import pytest
import trimesh
import warp as wp

from warp_animats import mesh
from warp_animats.water import TriangleArrays, Water, eval_water

PLATE = mesh.box((0.04, 0.005, 0.03), segments=1)  # the fish's plate
ELLIPSOID = trimesh.creation.icosphere(subdivisions=1, radius=1.0).apply_scale((0.03, 0.01, 0.015))  # the frog's


def random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def evaluate(water, tris, q, qd, com, *, jacobian, pressure="auto"):
    """``eval_water`` on numpy poses and twists: (wrenches [B, 6], Jacobians [B, 6, 6] or None), float64."""
    n = q.shape[0]
    f = wp.zeros(n, dtype=wp.spatial_vector, device="cpu")
    jac = wp.zeros(n, dtype=wp.spatial_matrix, device="cpu") if jacobian else None
    eval_water(
        water, tris, wp.array(q, dtype=wp.transform, device="cpu"), wp.array(qd, dtype=wp.spatial_vector, device="cpu"),
        wp.array(com, dtype=wp.vec3, device="cpu"), f, overwrite=True, drag_jac=jac, pressure=pressure,
    )
    return f.numpy().astype(np.float64), None if jac is None else jac.numpy().astype(np.float64)


@pytest.fixture
def bodies(rng):
    """Two copies of three bodies (the plate, the ellipsoid, a random polyhedron) at random poses and twists."""
    hull = trimesh.convex.convex_hull(rng.normal(size=(12, 3)) * [0.05, 0.03, 0.02])
    surfaces = [mesh.surface(m) for m in (PLATE, ELLIPSOID, hull)]
    com1 = np.stack([s.volume_centroid for s in surfaces]) + rng.uniform(-0.003, 0.003, (3, 3))
    tris = TriangleArrays.build(surfaces, copies=2, device="cpu", body_com=com1)
    n = 6
    q = np.c_[rng.uniform(-0.05, 0.05, (n, 3)), random_quats(rng, n)]
    qd = np.c_[rng.normal(0.0, 5.0, (n, 3)), rng.normal(0.0, 0.3, (n, 3))]
    return tris, q, qd, np.tile(com1, (2, 1))


def test_the_fast_path_gives_the_exact_rules_wrench_and_the_general_paths_jacobian(bodies):
    tris, q, qd, com = bodies
    water = Water(drag_rule="exact", buoyancy=False)
    fast, jac = evaluate(water, tris, q, qd, com, jacobian=True)
    exact, _ = evaluate(water, tris, q, qd, com, jacobian=False)  # the per-triangle closed forms
    # per-triangle pressure (zero here: no buoyancy) sends every body down the general path
    _, general_jac = evaluate(water, tris, q, qd, com, jacobian=True, pressure="triangles")
    for b in range(q.shape[0]):
        # float32 sums of 12-80 terms of either sign: measured 4e-7 of the largest entry; a wrong term is O(1)
        scale = np.abs(exact[b]).max()
        assert scale > 0.0
        np.testing.assert_allclose(fast[b], exact[b], rtol=0.0, atol=2e-6 * scale)
        np.testing.assert_allclose(jac[b], general_jac[b], rtol=0.0, atol=2e-6 * np.abs(general_jac[b]).max())
        assert np.array_equal(jac[b], jac[b].T)
    # the copies read the same triangles: the same pose and twist give the same wrench in either copy
    q2, qd2 = q.copy(), qd.copy()
    q2[3:], qd2[3:] = q[:3], qd[:3]
    again, jac2 = evaluate(water, tris, q2, qd2, com, jacobian=True)
    np.testing.assert_array_equal(again[3:], again[:3])
    np.testing.assert_array_equal(jac2[3:], jac2[:3])


def test_the_wrench_is_half_the_jacobian_times_the_twist(bodies):
    """The quadratic drag is homogeneous of degree 2 in the twist (Euler): F = J xi / 2 in the body frame."""
    tris, q, qd, com = bodies
    f, jac = evaluate(Water(drag_rule="exact", buoyancy=False), tris, q, qd, com, jacobian=True, pressure="triangles")
    for b in range(q.shape[0]):
        rot = trimesh.transformations.quaternion_matrix(np.r_[q[b, 6], q[b, 3:6]])[:3, :3]
        xi = np.r_[rot.T @ qd[b, :3], rot.T @ qd[b, 3:]]
        body_f = np.r_[rot.T @ f[b, :3], rot.T @ f[b, 3:]]
        np.testing.assert_allclose(0.5 * jac[b] @ xi, body_f, rtol=0.0, atol=2e-6 * np.abs(body_f).max())


@pytest.mark.parametrize(
    "kw",
    [dict(linear_drag=0.3), dict(skin_friction=0.02), dict(surface_height=0.0), dict(buoyancy=True)],
    ids=["linear-drag", "skin-friction", "surface", "buoyancy"],
)
def test_with_every_water_term_the_kernel_with_the_jacobian_gives_the_exact_rules_wrench(bodies, kw):
    """Linear drag, skin friction and a surface take the general path; closed-form buoyancy keeps the fast one."""
    tris, q, qd, com = bodies
    water = Water(drag_rule="exact", **kw)
    with_jac, _ = evaluate(water, tris, q, qd, com, jacobian=True)
    without, _ = evaluate(water, tris, q, qd, com, jacobian=False)
    np.testing.assert_allclose(with_jac, without, rtol=0.0, atol=2e-6 * np.abs(without).max())


def test_coplanar_triangles_share_one_plane():
    """A box face's two triangles are one plane (its moments lifted once); an icosphere's triangles are one each."""
    tris = TriangleArrays.build([mesh.surface(PLATE), mesh.surface(ELLIPSOID)], copies=2, device="cpu")
    start, end, first = (a.numpy() for a in (tris.plane_start, tris.plane_end, tris.plane_tri_start))
    np.testing.assert_array_equal(start, [0, 6, 0, 6])  # both copies read the one copy's planes
    np.testing.assert_array_equal(end, [6, 86, 6, 86])
    np.testing.assert_array_equal(np.diff(first), [2] * 6 + [1] * 80)
    normal = tris.plane_normal.numpy()[:6]
    np.testing.assert_allclose(np.abs(normal).sum(axis=1), 1.0, atol=1e-7)  # the box's six axis normals
    assert len({tuple(np.round(n).astype(int)) for n in normal}) == 6


def _recorded_kernel(water, tris, q, qd, com, pressure="auto"):
    n = q.shape[0]
    launches = eval_water(
        water, tris, wp.array(q, dtype=wp.transform, device="cpu"), wp.array(qd, dtype=wp.spatial_vector, device="cpu"),
        wp.array(com, dtype=wp.vec3, device="cpu"), wp.zeros(n, dtype=wp.spatial_vector, device="cpu"),
        overwrite=True, drag_jac=wp.zeros(n, dtype=wp.spatial_matrix, device="cpu"), pressure=pressure, record=True,
    )
    return launches[0].kernel.key


def test_where_no_pose_leaves_the_fast_path_its_kernel_is_compiled_without_the_general_one(bodies, monkeypatch):
    """No surface, no per-triangle pressure, the pressure drag alone: every body takes the fast path whatever its
    pose, so the launch uses the kernel without the general path (the same numbers bit for bit); anything that can
    send a body down the general path keeps the full kernel."""
    tris, q, qd, com = bodies
    water = Water(drag_rule="exact")  # buoyancy on (closed form: no surface), no surface
    assert _recorded_kernel(water, tris, q, qd, com) == "eval_water_exact_implicit_planar"
    planar = evaluate(water, tris, q, qd, com, jacobian=True)
    monkeypatch.setattr("warp_animats.water._always_planar", lambda *args: False)
    assert _recorded_kernel(water, tris, q, qd, com) == "eval_water_exact_implicit"
    full = evaluate(water, tris, q, qd, com, jacobian=True)
    monkeypatch.undo()
    assert np.array_equal(planar[0], full[0]) and np.array_equal(planar[1], full[1])
    for other, pressure in (
        (Water(drag_rule="exact", surface_height=0.0), "auto"),
        (Water(drag_rule="exact", linear_drag=0.1), "auto"),
        (Water(drag_rule="exact", skin_friction=0.01), "auto"),
        (water, "triangles"),
    ):
        assert _recorded_kernel(other, tris, q, qd, com, pressure) == "eval_water_exact_implicit"
