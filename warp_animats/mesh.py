"""Closed triangle meshes for rigid bodies, the surfaces the water forces act on.

Every body carries a closed, outward-oriented triangle mesh in body coordinates. Its triangles are the paper's
sub-surfaces: drag and pressure are evaluated per triangle. ``max_edge`` sets the resolution: every triangle edge
longer than it is split (``trimesh.remesh.subdivide_to_size``), so a large face becomes many small triangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a solid of uniform density, in its body frame.

    Attributes:
        volume: Volume, m^3.
        mass: Mass, kg.
        com: Centre of mass (= centroid of volume), shape [3], m.
        inertia: Inertia tensor about the centre of mass, shape [3, 3], kg m^2.
    """

    volume: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class TriangleSurface:
    """Per-triangle data of a closed mesh in body coordinates.

    Attributes:
        vertices: Triangle corners, shape [T, 3, 3] (triangle, corner, xyz), m.
        centroid: Triangle centroids, shape [T, 3], m.
        normal: Outward unit normals, shape [T, 3].
        area: Triangle areas, shape [T], m^2.
        volume: Enclosed volume, m^3.
        volume_centroid: Centroid of the enclosed volume, shape [3], m.
    """

    vertices: np.ndarray
    centroid: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    volume: float
    volume_centroid: np.ndarray

    @property
    def count(self) -> int:
        """Number of triangles ``T``."""
        return self.area.shape[0]


def _check_positive(name: str, values) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive and finite, got {values!r}")
    return arr


#: Default resolution of a box: segments along its longest side (the rotating-plate drag torque is then within 2.1 %
#: of the surface integral, see tests/test_water.py).
DEFAULT_SEGMENTS = 8


def box(size, *, segments: int = DEFAULT_SEGMENTS) -> trimesh.Trimesh:
    """A closed box (a plate when one side is thin) centred on the body origin, meshed as a grid per face.

    Each side of length ``a`` is cut into ``ceil(segments * a / max(size))`` equal pieces, so the triangles are about
    square and a thin plate's rims stay one strip wide.

    Args:
        size: Full extents (x, y, z), m.
        segments: Resolution: pieces along the longest side (1: 12 triangles).
    """
    extents = _check_positive("box size", size)
    if extents.shape != (3,):
        raise ValueError(f"box size must have 3 entries (x, y, z), got {size!r}")
    if not isinstance(segments, (int, np.integer)) or isinstance(segments, bool) or segments < 1:
        raise ValueError(f"box segments must be a positive integer, got {segments!r}")
    counts = [max(1, math.ceil(segments * e / extents.max() - 1e-9)) for e in extents]
    ticks = [np.linspace(-0.5 * e, 0.5 * e, n + 1) for e, n in zip(extents, counts)]
    vertices, faces = [], []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1.0, 1.0):
            gb, gc = np.meshgrid(ticks[b], ticks[c], indexing="ij")
            pts = np.zeros((gb.size, 3))
            pts[:, axis] = sign * 0.5 * extents[axis]
            pts[:, b] = gb.ravel()
            pts[:, c] = gc.ravel()
            nc = len(ticks[c])
            i, j = np.meshgrid(np.arange(len(ticks[b]) - 1), np.arange(nc - 1), indexing="ij")
            v00 = (i * nc + j).ravel()
            v10, v01, v11 = v00 + nc, v00 + 1, v00 + nc + 1
            quad = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
            if sign < 0:  # (b, c, axis) is right-handed: flip the winding on the negative side
                quad = quad[:, ::-1]
            offset = sum(len(v) for v in vertices)
            vertices.append(pts)
            faces.append(quad + offset)
    return trimesh.Trimesh(vertices=np.concatenate(vertices), faces=np.concatenate(faces), process=True)


def ellipsoid(radii, *, subdivisions: int = 2, max_edge: float | None = None) -> trimesh.Trimesh:
    """A closed polyhedral ellipsoid (a scaled icosphere) centred on the body origin.

    Args:
        radii: Semi-axes (a, b, c), m.
        subdivisions: Icosphere subdivision level (0: 20 faces, each level x4).
        max_edge: Optional further refinement, m.
    """
    r = _check_positive("ellipsoid radii", radii)
    if r.shape != (3,):
        raise ValueError(f"ellipsoid radii must have 3 entries (a, b, c), got {radii!r}")
    if not isinstance(subdivisions, (int, np.integer)) or not 0 <= subdivisions <= 6:
        raise ValueError(f"ellipsoid subdivisions must be an integer in [0, 6], got {subdivisions!r}")
    mesh = trimesh.creation.icosphere(subdivisions=int(subdivisions), radius=1.0)
    mesh.apply_scale(r)
    return refine(mesh, max_edge=max_edge)


def refine(mesh: trimesh.Trimesh, *, max_edge: float | None) -> trimesh.Trimesh:
    """Splits triangles until no edge is longer than ``max_edge`` (the paper's n sub-surfaces)."""
    if max_edge is None:
        return mesh
    if not math.isfinite(max_edge) or max_edge <= 0.0:
        raise ValueError(f"max_edge must be positive and finite, got {max_edge!r}")
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=max_edge, max_iter=20)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=True)


def check_closed(mesh: trimesh.Trimesh, *, name: str = "mesh") -> None:
    """Raises ValueError unless ``mesh`` is closed, consistently wound outward and encloses a positive volume.

    Buoyancy integrates pressure over the surface, which equals ``rho V g`` only for a closed mesh.
    """
    if not mesh.is_watertight:
        raise ValueError(f"{name} is not closed (watertight): buoyancy needs a volume; close the mesh")
    if not mesh.is_winding_consistent:
        raise ValueError(f"{name} has inconsistent triangle winding; fix the face orientation")
    if not mesh.volume > 0.0:
        raise ValueError(f"{name} has non-positive volume ({mesh.volume:g} m^3): its normals point inward")


def surface(mesh: trimesh.Trimesh, *, name: str = "mesh") -> TriangleSurface:
    """Per-triangle corners, centroids, outward normals and areas of a closed mesh."""
    check_closed(mesh, name=name)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    keep = norm > 1e-14  # degenerate slivers carry no area and no direction
    tri, cross, norm = tri[keep], cross[keep], norm[keep]
    props = trimesh.triangles.mass_properties(mesh.triangles, density=1.0, skip_inertia=True)
    return TriangleSurface(
        vertices=tri,
        centroid=tri.mean(axis=1),
        normal=cross / norm[:, None],
        area=0.5 * norm,
        volume=float(props.volume),
        volume_centroid=np.asarray(props.center_mass, dtype=np.float64),
    )


def mass_properties(mesh: trimesh.Trimesh, density: float, *, name: str = "mesh") -> MassProperties:
    """Volume, mass, centre of mass and inertia about it of a closed mesh of uniform ``density`` (kg/m^3)."""
    if not math.isfinite(density) or density <= 0.0:
        raise ValueError(f"{name}: density must be positive and finite, got {density!r} kg/m^3")
    check_closed(mesh, name=name)
    props = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    return MassProperties(
        volume=float(props.volume),
        mass=float(props.mass),
        com=np.asarray(props.center_mass, dtype=np.float64),
        inertia=np.asarray(props.inertia, dtype=np.float64),
    )
