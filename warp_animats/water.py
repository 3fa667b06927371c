"""The water environment: parameters, per-triangle surface arrays, and the launcher of the water kernel.

Drag follows the paper's eq. 3, ``F_i = 1/2 rho C_w s_i u_i^2``, per mesh triangle at its centroid, on the faces that
lead into the flow. Buoyancy is the hydrostatic pressure ``rho g depth`` integrated exactly over each triangle (clipped
at the water surface when there is one); over a closed, fully submerged mesh it sums to ``rho V g`` up through the
centroid of volume (the paper's eq. 1, at the right point). Gravity is applied by the integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels import water as water_kernels
from .mesh import TriangleSurface


@dataclass(frozen=True)
class Water:
    """Parameters of the water (SI units).

    Attributes:
        density: rho, kg/m^3 (fresh water: 1000).
        drag_coefficient: C_w of the quadratic drag, dimensionless (1.0: between a sphere, ~0.5, and a flat plate
            normal to the flow, ~1.2-2; the paper does not give its value).
        linear_drag: Optional viscous term per unit area, N s/m^3 (0: off).
        skin_friction: Optional tangential skin-friction coefficient C_f, dimensionless (0: off).
        current: Uniform water velocity, m/s, world frame.
        surface_height: Height of the water surface along +z, m; None: no surface (everything is submerged).
        gravity: Magnitude of gravity for the hydrostatic pressure, m/s^2 (the integrator applies the same g).
        buoyancy: Whether hydrostatic pressure acts.
    """

    density: float = 1000.0
    drag_coefficient: float = 1.0
    linear_drag: float = 0.0
    skin_friction: float = 0.0
    current: tuple = (0.0, 0.0, 0.0)
    surface_height: float | None = None
    gravity: float = 9.81
    buoyancy: bool = True

    def __post_init__(self):
        for name in ("density", "drag_coefficient", "gravity"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"Water.{name} must be a positive finite number, got {value!r}")
        for name in ("linear_drag", "skin_friction"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"Water.{name} must be a non-negative finite number, got {value!r}")
        cur = np.asarray(self.current, dtype=np.float64)
        if cur.shape != (3,) or not np.all(np.isfinite(cur)):
            raise ValueError(f"Water.current must be 3 finite numbers (m/s), got {self.current!r}")
        if self.surface_height is not None and not math.isfinite(self.surface_height):
            raise ValueError(f"Water.surface_height must be finite or None, got {self.surface_height!r}")


@dataclass
class TriangleArrays:
    """Per-triangle data of every body of every copy, on the device.

    Attributes:
        tri_body: Body index per triangle, int32 [T].
        tri_vertex: Corners in body coordinates, vec3 [T, 3], m.
        tri_centroid: Centroids in body coordinates, vec3 [T], m.
        tri_normal: Outward unit normals in body coordinates, vec3 [T].
        tri_area: Areas, float32 [T], m^2.
        tri_count: Triangles of all copies ``T``.
        tris_per_copy: Triangles of one copy.
    """

    tri_body: wp.array
    tri_vertex: wp.array
    tri_centroid: wp.array
    tri_normal: wp.array
    tri_area: wp.array
    tri_count: int
    tris_per_copy: int

    @classmethod
    def build(cls, surfaces: list[TriangleSurface], *, copies: int, device=None) -> TriangleArrays:
        """Stacks the surfaces of one copy's bodies and tiles them over ``copies`` (body ``c * B + b``)."""
        nb = len(surfaces)
        body = np.concatenate([np.full(s.count, b, dtype=np.int32) for b, s in enumerate(surfaces)])
        per_copy = body.shape[0]
        body_all = (body[None, :] + nb * np.arange(copies, dtype=np.int32)[:, None]).ravel()

        def tile(a):
            a = np.concatenate(a, axis=0).astype(np.float32)
            return np.tile(a, (copies,) + (1,) * (a.ndim - 1))

        return cls(
            tri_body=wp.array(body_all, dtype=wp.int32, device=device),
            tri_vertex=wp.array(tile([s.vertices for s in surfaces]), dtype=wp.vec3, device=device),
            tri_centroid=wp.array(tile([s.centroid for s in surfaces]), dtype=wp.vec3, device=device),
            tri_normal=wp.array(tile([s.normal for s in surfaces]), dtype=wp.vec3, device=device),
            tri_area=wp.array(tile([s.area for s in surfaces]), dtype=wp.float32, device=device),
            tri_count=int(body_all.shape[0]),
            tris_per_copy=int(per_copy),
        )


def eval_water(
    water: Water,
    tris: TriangleArrays,
    body_q: wp.array,
    body_qd: wp.array,
    body_com: wp.array,
    body_f: wp.array,
) -> None:
    """Adds drag and buoyancy of every triangle to ``body_f`` (torque about the centre of mass, force; world)."""
    if tris.tri_count == 0:
        return
    wp.launch(
        water_kernels.eval_water,
        dim=tris.tri_count,
        inputs=[
            body_q,
            body_qd,
            body_com,
            tris.tri_body,
            tris.tri_vertex,
            tris.tri_centroid,
            tris.tri_normal,
            tris.tri_area,
            wp.vec3(0.0, 0.0, 1.0),
            float(water.density),
            float(water.gravity),
            float(water.drag_coefficient),
            float(water.linear_drag),
            float(water.skin_friction),
            wp.vec3(*[float(c) for c in water.current]),
            float(water.surface_height) if water.surface_height is not None else 0.0,
            int(water.surface_height is not None),
            int(water.buoyancy),
        ],
        outputs=[body_f],
        device=body_f.device,
    )
