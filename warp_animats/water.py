"""The water environment: parameters, per-triangle surface arrays, the launcher of the water kernels, and
``water_wrench``, the force and torque on one body for a given twist (the same kernels).

Drag follows the paper's eq. 3, ``F_i = 1/2 rho C_w s_i u_i^2``, per mesh triangle on the faces that lead into the
flow: at the triangle's centroid (``drag_rule="centroid"``) or integrated exactly over the triangle's wet, leading
part (``"exact"``: the limit of infinitely fine sub-surfaces, at any mesh resolution; docs/design/water.md).
Buoyancy is the hydrostatic pressure ``rho g depth`` integrated exactly over each triangle (clipped at the water
surface when there is one); over a closed, fully submerged mesh it sums to ``rho V g`` up through the centroid of
volume (the paper's eq. 1, at the right point). Gravity is applied by the integrator. With
``drag_integration = "implicit"`` the water kernel also writes each body's drag Jacobian and
:func:`eval_implicit_drag` makes the step's velocity change linearly implicit in the drag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from . import mesh as meshlib
from .kernels import impacts as impact_kernels
from .kernels import water as water_kernels
from .kernels import water_implicit as water_implicit_kernels
from .mesh import TriangleSurface
from .placeholders import placeholder
from .scene.spec import DRAG_INTEGRATIONS, DRAG_RULES, Water

__all__ = [
    "DRAG_INTEGRATIONS",
    "DRAG_RULES",
    "TriangleArrays",
    "Water",
    "eval_implicit_drag",
    "eval_water",
    "water_wrench",
]


#: The water kernel of each drag rule, without and with the drag Jacobian (``kernels/water.py``; same arguments).
_WATER_KERNELS = {
    ("centroid", False): water_kernels.eval_water_centroid,
    ("exact", False): water_kernels.eval_water_exact,
    ("centroid", True): water_kernels.eval_water_centroid_implicit,
    ("exact", True): water_kernels.eval_water_exact_implicit,
}


@dataclass
class TriangleArrays:
    """Per-triangle data of every body of every copy, and per-body scratch of the water kernels, on the device.

    Attributes:
        tri_body: Body index per triangle, int32 [T].
        tri_vertex: Corners in body coordinates, vec3 [T, 3], m.
        tri_centroid: Centroids in body coordinates, vec3 [T], m.
        tri_normal: Outward unit normals in body coordinates, vec3 [T].
        tri_area: Areas, float32 [T], m^2.
        body_radius: Largest distance of a vertex from the centre of mass, float32 [B], m.
        body_volume: Enclosed volume, float32 [B], m^3.
        body_volume_centroid: Centroid of volume in body coordinates, vec3 [B], m.
        body_tri_start: First triangle of each body, int32 [B + 1] (body ``b`` owns triangles
            ``body_tri_start[b]`` to ``body_tri_start[b + 1] - 1``; the last entry is ``T``).
        tri_count: Triangles of all copies ``T``.
        tris_per_copy: Triangles of one copy.
        plane_start: Each body's first plane in the one-copy ``plane_*`` arrays, int32 [B] (a plane: the body's
            triangles that share one, with their normal; the water's fast path, ``kernels/water_planar.py``, reads
            one copy's planes for every copy and lifts each plane's moments once).
        plane_end: One past its last, int32 [B].
        plane_tri_start: Each plane's first triangle in ``plane_corner`` and ``plane_area``, int32 [P1 + 1].
        plane_normal: Each plane's outward unit normal, body coordinates, vec3 [P1].
        plane_t1: A unit vector in the plane, vec3 [P1].
        plane_t2: ``n x t1``, vec3 [P1].
        plane_corner: ``n x p`` of each corner ``p`` (body coordinates, m) in its plane's basis ``(t1, t2)``, the
            triangles by plane, vec2 [T1, 3].
        plane_area: Their areas, float32 [T1], m^2.
    """

    tri_body: wp.array
    tri_vertex: wp.array
    tri_centroid: wp.array
    tri_normal: wp.array
    tri_area: wp.array
    body_radius: wp.array
    body_volume: wp.array
    body_volume_centroid: wp.array
    body_tri_start: wp.array
    tri_count: int
    tris_per_copy: int
    plane_start: wp.array
    plane_end: wp.array
    plane_tri_start: wp.array
    plane_normal: wp.array
    plane_t1: wp.array
    plane_t2: wp.array
    plane_corner: wp.array
    plane_area: wp.array

    @property
    def body_count(self) -> int:
        """Bodies of all copies."""
        return self.body_radius.shape[0]

    @classmethod
    def build(
        cls, surfaces: list[TriangleSurface], *, copies: int, device=None, body_com: np.ndarray | None = None
    ) -> TriangleArrays:
        """Stacks the surfaces of one copy's bodies and tiles them over ``copies`` (body ``c * B + b``).

        Args:
            surfaces: One closed surface per body of one copy.
            copies: Number of copies.
            device: Warp device.
            body_com: Centre of mass per body of one copy [B, 3] (default: the centroid of volume).
        """
        nb = len(surfaces)
        body = np.concatenate([np.full(s.count, b, dtype=np.int32) for b, s in enumerate(surfaces)])
        per_copy = body.shape[0]
        body_all = (body[None, :] + nb * np.arange(copies, dtype=np.int32)[:, None]).ravel()
        volume = np.array([s.volume for s in surfaces])
        centroid = np.stack([s.volume_centroid for s in surfaces])
        com = centroid if body_com is None else np.asarray(body_com, dtype=np.float64)
        radius = np.array([np.linalg.norm(s.vertices.reshape(-1, 3) - c, axis=1).max() for s, c in zip(surfaces, com)])

        def tile(a):
            a = np.concatenate(a, axis=0).astype(np.float32) if isinstance(a, list) else a.astype(np.float32)
            return np.tile(a, (copies,) + (1,) * (a.ndim - 1))

        counts = np.tile(np.array([s.count for s in surfaces], dtype=np.int64), copies)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)  # bodies' triangles are contiguous
        planes = _planes(surfaces)

        def array(a, dtype):
            return wp.array(np.ascontiguousarray(a, dtype=np.float32), dtype=dtype, device=device)

        return cls(
            tri_body=wp.array(body_all, dtype=wp.int32, device=device),
            tri_vertex=wp.array(tile([s.vertices for s in surfaces]), dtype=wp.vec3, device=device),
            tri_centroid=wp.array(tile([s.centroid for s in surfaces]), dtype=wp.vec3, device=device),
            tri_normal=wp.array(tile([s.normal for s in surfaces]), dtype=wp.vec3, device=device),
            tri_area=wp.array(tile([s.area for s in surfaces]), dtype=wp.float32, device=device),
            body_radius=wp.array(tile(radius * (1.0 + 1e-5)), dtype=wp.float32, device=device),
            body_volume=wp.array(tile(volume), dtype=wp.float32, device=device),
            body_volume_centroid=wp.array(tile(centroid), dtype=wp.vec3, device=device),
            body_tri_start=wp.array(start, dtype=wp.int32, device=device),
            tri_count=int(body_all.shape[0]),
            tris_per_copy=int(per_copy),
            plane_start=wp.array(np.tile(planes["start"], copies), dtype=wp.int32, device=device),
            plane_end=wp.array(np.tile(planes["end"], copies), dtype=wp.int32, device=device),
            plane_tri_start=wp.array(planes["tri_start"], dtype=wp.int32, device=device),
            plane_normal=array(planes["normal"], wp.vec3),
            plane_t1=array(planes["t1"], wp.vec3),
            plane_t2=array(planes["t2"], wp.vec3),
            plane_corner=array(planes["corner"], wp.vec2),
            plane_area=array(planes["area"], wp.float32),
        )


def _planes(surfaces: list[TriangleSurface]) -> dict:
    """One copy's triangles grouped by plane per body (float64, then stored as float32): triangles whose unit
    normals and offsets ``n . p`` agree to 1e-9 (of the body's size) share a plane, its first triangle's normal and
    its basis ``t1`` (the normal crossed with the axis least aligned with it), ``t2 = n x t1``; each corner as
    ``n x p`` in that basis. Coplanar triangles that are not neighbours may share one too: their moments add."""
    out = {k: [] for k in ("start", "end", "tri_start", "normal", "t1", "t2", "corner", "area")}
    out["tri_start"].append(0)
    for surf in surfaces:
        v = surf.vertices.astype(np.float64)
        n_all = surf.normal.astype(np.float64)
        n_all = n_all / np.linalg.norm(n_all, axis=1, keepdims=True)
        offset = np.einsum("tj,tj->t", n_all, v[:, 0])
        grid = 1e-9 * max(1e-3, float(np.abs(v).max()))
        groups: dict = {}
        for t in range(surf.count):
            key = (*np.round(n_all[t] / 1e-9).astype(np.int64).tolist(), round(float(offset[t]) / grid))
            groups.setdefault(key, []).append(t)
        out["start"].append(len(out["normal"]))
        for members in groups.values():
            n = n_all[members[0]]
            t1 = np.cross(n, np.eye(3)[np.argmin(np.abs(n))])
            t1 /= np.linalg.norm(t1)
            t2 = np.cross(n, t1)
            for t in members:
                c = np.cross(n, v[t])
                out["corner"].append(np.stack([c @ t1, c @ t2], axis=-1))
                out["area"].append(surf.area[t])
            out["normal"].append(n)
            out["t1"].append(t1)
            out["t2"].append(t2)
            out["tri_start"].append(len(out["area"]))
        out["end"].append(len(out["normal"]))
    shapes = {"normal": (-1, 3), "t1": (-1, 3), "t2": (-1, 3), "corner": (-1, 3, 2)}  # also when empty
    index = ("start", "end", "tri_start")
    return {
        k: np.asarray(x, dtype=np.int32 if k in index else np.float64).reshape(shapes.get(k, (-1,)))
        for k, x in out.items()
    }


_PRESSURE_MODES = {"auto": 1, "triangles": 2}


def eval_water(
    water: Water,
    tris: TriangleArrays,
    body_q: wp.array,
    body_qd: wp.array,
    body_com: wp.array,
    body_f: wp.array,
    *,
    pressure: str = "auto",
    overwrite: bool = False,
    drag_jac: wp.array | None = None,
    mask: tuple[wp.array, int] | None = None,
    record: bool = False,
) -> list | None:
    """Adds drag and buoyancy of every triangle to ``body_f`` (torque about the centre of mass, force; world).

    The drag follows ``water.drag_rule``; one launch, one thread per body (``kernels/water.py``).

    Args:
        water: Water parameters.
        tris: Triangle and per-body arrays of every copy.
        body_q: Body transforms, transform [B].
        body_qd: Body twists (angular velocity, velocity of the centre of mass), world, spatial_vector [B].
        body_com: Centres of mass in body coordinates, vec3 [B].
        body_f: Wrenches to add to, spatial_vector [B].
        pressure: ``"auto"``: per-triangle pressure only for bodies that reach the surface, the identical closed
            form ``rho V g`` through the centroid of volume for the others (the fast path); ``"triangles"``:
            per-triangle pressure for every body (the reference the tests compare the fast path with).
        overwrite: Store the water wrench into ``body_f`` instead of adding it (no need to clear it first).
        drag_jac: Optional output, spatial_matrix [B]: each body's pressure-drag Jacobian ``dF/d(omega, v)`` in its
            body frame (rows and columns angular then linear; N s/m, N s, N m s), for :func:`eval_implicit_drag`.
        mask: Optional ``(copy_list, bodies_per_copy)``: only the bodies of the copies listed in the int32
            ``copy_list`` (the copies, then -1; ``ImpactSplit.copy_list``) are computed, the others' ``body_f`` (and
            ``drag_jac``) left as they were (the substeps of refined impacts).
        record: Return the launch (in a list) as a ``wp.Launch`` object, not run, for replay with ``.launch()``.

    Returns:
        The recorded launches when ``record``, else None.
    """
    if tris.tri_count == 0:
        return [] if record else None
    if pressure not in _PRESSURE_MODES:
        raise ValueError(f"pressure must be one of {sorted(_PRESSURE_MODES)}, got {pressure!r}")
    mode = _PRESSURE_MODES[pressure] if water.buoyancy else 0
    device = body_f.device
    up = wp.vec3(0.0, 0.0, 1.0)
    has_surface = int(water.surface_height is not None)
    surface = float(water.surface_height) if water.surface_height is not None else 0.0
    if drag_jac is not None and drag_jac.shape[0] < tris.body_count:
        raise ValueError(f"drag_jac holds {drag_jac.shape[0]} matrices; the model has {tris.body_count} bodies")
    kernel = _WATER_KERNELS[(water.drag_rule, drag_jac is not None)]
    if kernel is water_kernels.eval_water_exact_implicit and _always_planar(water, has_surface, mode):
        kernel = water_kernels.eval_water_exact_implicit_planar  # the same results, without the general path
    if mask is not None:  # the same kernel, masked (kernels/impacts.py)
        kernel = {
            water_kernels.eval_water_centroid: impact_kernels.eval_water_centroid_masked,
            water_kernels.eval_water_exact: impact_kernels.eval_water_exact_masked,
            water_kernels.eval_water_centroid_implicit: impact_kernels.eval_water_centroid_implicit_masked,
            water_kernels.eval_water_exact_implicit: impact_kernels.eval_water_exact_implicit_masked,
            water_kernels.eval_water_exact_implicit_planar: impact_kernels.eval_water_exact_implicit_planar_masked,
        }[kernel]
    copy_list, mask_bodies = mask if mask is not None else (placeholder(wp.int32, device), 1)
    launch = wp.launch(
        kernel,
        dim=tris.body_count,
        inputs=[
            body_q,
            body_qd,
            body_com,
            tris.body_radius,
            tris.body_volume,
            tris.body_volume_centroid,
            tris.body_tri_start,
            tris.tri_vertex,
            tris.tri_centroid,
            tris.tri_normal,
            tris.tri_area,
            tris.plane_start,
            tris.plane_end,
            tris.plane_tri_start,
            tris.plane_normal,
            tris.plane_t1,
            tris.plane_t2,
            tris.plane_corner,
            tris.plane_area,
            up,
            wp.vec3(*[float(c) for c in water.current]),
            surface,
            has_surface,
            mode,
            float(water.density),
            float(water.gravity),
            float(water.drag_coefficient),
            float(water.linear_drag),
            float(water.skin_friction),
            int(overwrite),
            copy_list,
            int(mask_bodies),
        ],
        outputs=[body_f, drag_jac if drag_jac is not None else placeholder(wp.spatial_matrix, device)],
        device=device,
        record_cmd=record,
    )
    return [launch] if record else None


def _always_planar(water: Water, has_surface: int, mode: int) -> bool:
    """Whether every body takes the water kernel's fast path whatever its pose: no surface to reach, no per-triangle
    pressure asked for, the pressure drag alone (``kernels/water.py``, ``planar``)."""
    return has_surface == 0 and mode != _PRESSURE_MODES["triangles"] and water.linear_drag == 0.0 and (
        water.skin_friction == 0.0
    )




def eval_implicit_drag(
    model, body_q, body_qd, drag_jac, body_f, dt: float, *, inverse_mass6=None, kick=None, mask=None,
    record: bool = False,
):
    """Replaces every body's wrench in ``body_f`` by the one with which the explicit unconstrained step makes the
    linearly implicit velocity change ``(M - dt J / 2)^-1 dt F`` (``kernels/water_implicit.py``; the drag and ``J``
    evaluated at ``body_qd``).

    Args:
        model: The :class:`warp_animats.physics.Model` (masses, inertias, added mass, gravity).
        body_q: Body transforms at the step's start, transform [B].
        body_qd: Twists at the step's start (what the step integrates from, and the drag was evaluated at),
            spatial_vector [B], world.
        drag_jac: The drag Jacobians of :func:`eval_water`, spatial_matrix [B], body frame.
        body_f: Every force of the step (torque about the centre of mass, force; world), rewritten in place.
        dt: The step, s.
        inverse_mass6: Optional output, spatial_matrix [B]: ``(M - dt J / 2)^-1`` in the world frame (rows and
            columns angular then linear), for the hinge projection (``Solver.inverse_mass6``).
        kick: Optional float32 [B]: each body's kick length, s, where it is not ``dt`` (refined impacts: a step
            after one of another length; ``dt`` then only converts the velocity change into the step's wrench).
        mask: Optional int32 [copies], the copies to compute, then -1 (``ImpactSplit.copy_list``): only their
            bodies are computed (the substeps of refined impacts).
        record: Return the launch (in a list), not run.
    """
    added = bool(model.has_added_mass)
    if inverse_mass6 is None:
        inverse_mass6 = wp.zeros(model.body_count, dtype=wp.spatial_matrix, device=model.device)
    launch = wp.launch(
        water_implicit_kernels.eval_implicit_drag if mask is None else impact_kernels.eval_implicit_drag_masked,
        dim=model.body_count,
        inputs=[
            body_q,
            body_qd,
            model.body_mass,
            model.body_inertia,
            model.body_added_mass if added else model.body_inertia,
            model.body_added_inertia if added else model.body_inertia,
            drag_jac,
            wp.vec3(*model.gravity),
            int(added),
            float(dt),
            placeholder(float, model.device) if kick is None else kick,
            int(kick is not None),
            placeholder(wp.int32, model.device) if mask is None else mask,
            int(model.bodies_per_copy),
        ],
        outputs=[body_f, inverse_mass6],
        device=model.device,
        record_cmd=record,
    )
    return [launch] if record else None


def water_wrench(
    mesh,
    *,
    linear_velocity,
    angular_velocity,
    density: float = 1000.0,
    drag_coefficient: float = 1.0,
    drag_rule: str = "exact",
    linear_drag: float = 0.0,
    skin_friction: float = 0.0,
    current=(0.0, 0.0, 0.0),
    com=None,
    orientation=None,
    position=None,
    surface_height: float | None = None,
    buoyancy: bool = False,
    gravity: float = 9.81,
    about=None,
    device=None,
    jacobian: bool = False,
) -> tuple:
    """Water force and torque on one rigid body, by the kernels the simulator runs (float32, as in a step).

    Args:
        mesh: Closed, outward-wound surface: a ``trimesh.Trimesh`` or a :class:`~warp_animats.mesh.TriangleSurface`,
            body coordinates, m.
        linear_velocity: Velocity of the centre of mass, world frame, [3], m/s.
        angular_velocity: Angular velocity, world frame, [3], rad/s.
        density: Water density rho, kg/m^3.
        drag_coefficient: C_w of the quadratic drag, dimensionless.
        drag_rule: ``"exact"`` (default) or ``"centroid"``, see :class:`Water`.
        linear_drag: Linear drag per unit area, N s/m^3.
        skin_friction: Skin-friction coefficient C_f, dimensionless.
        current: Water velocity, world frame, [3], m/s.
        com: Centre of mass in body coordinates, [3], m (default: the centroid of volume).
        orientation: Body orientation, quaternion (x, y, z, w) (default: identity).
        position: World position of the body origin, [3], m (default: the world origin).
        surface_height: Water surface height along +z, m (None: no surface, all submerged).
        buoyancy: Whether hydrostatic pressure acts (gravity itself is not included).
        gravity: g for the hydrostatic pressure, m/s^2.
        about: World point the torque is taken about, [3], m (default: the centre of mass).
        device: Warp device (default: ``"cpu"``).
        jacobian: Also return the pressure drag's Jacobian (see :func:`eval_water`'s ``drag_jac``).

    Returns:
        (force [3] in N, torque [3] in N m), world frame, float64 arrays; with ``jacobian`` a third item, the
        Jacobian of the drag wrench (torque about the centre of mass, force) with respect to the twist (angular
        velocity, velocity of the centre of mass), both in the body frame, float64 [6, 6].
    """
    surf = mesh if isinstance(mesh, TriangleSurface) else meshlib.surface(mesh)
    water = Water(
        density=density,
        drag_coefficient=drag_coefficient,
        linear_drag=linear_drag,
        skin_friction=skin_friction,
        current=tuple(float(c) for c in np.asarray(current, dtype=np.float64).reshape(3)),
        surface_height=surface_height,
        gravity=gravity,
        buoyancy=buoyancy,
        drag_rule=drag_rule,
    )
    vectors = {"linear_velocity": linear_velocity, "angular_velocity": angular_velocity}
    vectors["com"] = surf.volume_centroid if com is None else com
    vectors["position"] = np.zeros(3) if position is None else position
    vec = {}
    for name, value in vectors.items():
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"water_wrench: {name} must be 3 finite numbers, got {value!r}")
        vec[name] = arr
    quat = np.array([0.0, 0.0, 0.0, 1.0]) if orientation is None else np.asarray(orientation, dtype=np.float64)
    if quat.shape != (4,) or not np.all(np.isfinite(quat)) or np.linalg.norm(quat) == 0.0:
        raise ValueError(f"water_wrench: orientation must be a nonzero quaternion (x, y, z, w), got {orientation!r}")
    quat = quat / np.linalg.norm(quat)
    device = wp.get_device("cpu" if device is None else device)
    tris = TriangleArrays.build([surf], copies=1, device=device, body_com=vec["com"][None, :])
    q = wp.array([np.r_[vec["position"], quat]], dtype=wp.transform, device=device)
    qd = wp.array([np.r_[vec["angular_velocity"], vec["linear_velocity"]]], dtype=wp.spatial_vector, device=device)
    c = wp.array([vec["com"]], dtype=wp.vec3, device=device)
    f = wp.zeros(1, dtype=wp.spatial_vector, device=device)
    jac = wp.zeros(1, dtype=wp.spatial_matrix, device=device) if jacobian else None
    eval_water(water, tris, q, qd, c, f, overwrite=True, drag_jac=jac)
    out = f.numpy()[0].astype(np.float64)
    force, torque = out[3:], out[:3]
    if about is not None:
        point = np.asarray(about, dtype=np.float64)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"water_wrench: about must be 3 finite numbers, got {about!r}")
        x_com = vec["position"] + _rotate(quat, vec["com"])
        torque = torque + np.cross(x_com - point, force)
    if jacobian:
        return force, torque, jac.numpy()[0].astype(np.float64)
    return force, torque


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates ``v`` by the unit quaternion ``q`` (x, y, z, w)."""
    u, w = q[:3], q[3]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
