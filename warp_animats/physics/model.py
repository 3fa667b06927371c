"""The articulated model: what never changes while copies of an animat swim (bodies, hinges, their parameters).

:func:`build_model` validates the definitions once and lays ``copies`` identical animats out in one model (body
``c * bodies_per_copy + b``, hinge ``c * hinges_per_copy + h``); copies never interact. :meth:`Model.check_step`
refuses a step too coarse for an explicit hinge spring, damper or soft end stop, naming the hinge and the fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..transforms import quat_to_matrix
from . import backend
from .state import Control, State

__all__ = ["BodyDef", "HingeDef", "Model", "build_model"]


@dataclass(frozen=True)
class BodyDef:
    """A rigid body of uniform density with a closed triangle mesh in body coordinates.

    Attributes:
        name: Unique name.
        mesh: Closed triangle mesh (``trimesh.Trimesh``), body frame, m.
        density: kg/m^3.
        position: World position of the body origin at rest, m.
        rotation: World rotation at rest, quaternion (x, y, z, w).
        added_mass: The water's added mass ``(A, D)``: translational (kg) and rotational (kg m^2) tensors,
            symmetric positive semi-definite 3x3 each, in the body frame about the centre of mass (no coupling
            block: a shape symmetric about its centre of mass, ``warp_animats.added_mass``); None: none. A model
            with any integrates it implicitly (docs/design/added_mass.md).
    """

    name: str
    mesh: object
    density: float
    position: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0, 1.0)
    added_mass: tuple | None = None


@dataclass(frozen=True)
class HingeDef:
    """A one-degree-of-freedom hinge between two bodies.

    Attributes:
        name: Unique name.
        parent: Index of the parent body.
        child: Index of the child body.
        anchor: World position of the hinge at rest, m.
        axis: World direction of the hinge axis at rest (normalised here).
        limit_lower: Lower angle limit, rad.
        limit_upper: Upper angle limit, rad.
        drive_ke: Torsional stiffness toward the hinge's target angle, N m/rad (0: free hinge); the target is 0
            (a passive spring) unless a drive sets it. An explicit torque unless ``servo``: stable while
            ``dt sqrt(drive_ke / I) <= 1`` (``I``: the two bodies' reduced inertia about the hinge).
        drive_kd: Damping of the hinge's relative rotation, N m s/rad: an explicit torque ``-drive_kd dtheta/dt``;
            stable while ``drive_kd dt / I <= 0.5``.
        limit_ke: Stiffness of soft end stops beyond the limits, N m/rad; 0: hard limits (projected by the solver).
        limit_kd: Damping of the soft end stops, N m s/rad (only while in a stop; a stop never pulls).
        servo: Enforce ``drive_ke`` in the solver as a compliant constraint (XPBD, ``1 / drive_ke``) instead: stable
            at any stiffness, first order. ``drive_kd`` stays an explicit torque.
    """

    name: str
    parent: int
    child: int
    anchor: tuple
    axis: tuple
    limit_lower: float = -math.pi
    limit_upper: float = math.pi
    drive_ke: float = 0.0
    drive_kd: float = 0.0
    limit_ke: float = 0.0
    limit_kd: float = 0.0
    servo: bool = False


@dataclass
class Model:
    """``copies`` identical articulated animats: everything that stays constant during a rollout.

    Attributes:
        device: The Warp device of every array.
        copies: Number of replicated animats.
        bodies_per_copy: Bodies of one animat (body 0 is its free root).
        hinges_per_copy: Hinges of one animat.
        gravity: Gravity vector, m/s^2, world (3 floats; assign a new tuple to change it before stepping).
        body_q_rest: Rest transforms of the body origins, transform [B], world.
        body_com: Centre of mass in body coordinates, vec3 [B], m.
        body_mass: Mass, float32 [B], kg.
        body_inertia: Inertia about the centre of mass, body frame, mat33 [B], kg m^2.
        body_inv_mass: Inverse mass, float32 [B], 1/kg.
        body_inv_inertia: Inverse inertia, body frame, mat33 [B], 1/(kg m^2).
        copy_body_mass: Mass per body of one copy, float64 [bodies_per_copy], kg.
        copy_body_volume: Volume per body of one copy, float64 [bodies_per_copy], m^3.
        copy_body_com: Centre of mass per body of one copy, body frame, float64 [bodies_per_copy, 3], m.
        hinge_name: Names of one copy's hinges.
        hinge_parent: Parent body per hinge (global index), int32 [H].
        hinge_child: Child body per hinge (global index), int32 [H].
        hinge_X_p: Hinge frame in the parent body's frame, transform [H].
        hinge_X_c: Hinge frame in the child body's frame, transform [H].
        hinge_axis: Hinge axis in the hinge frame, vec3 [H].
        hinge_lower: Lower angle limit, float32 [H], rad.
        hinge_upper: Upper angle limit, float32 [H], rad.
        hinge_stiffness: Explicit torsional stiffness toward the target, float32 [H], N m/rad.
        hinge_servo_ke: Servo stiffness toward the target, enforced by the solver, float32 [H], N m/rad.
        hinge_damping: Explicit damping of the relative rotation, float32 [H], N m s/rad.
        hinge_limit_ke: Soft end-stop stiffness (0: hard limits), float32 [H], N m/rad.
        hinge_limit_kd: Soft end-stop damping, float32 [H], N m s/rad.
        hinge_inertia: Reduced inertia of each hinge's two bodies about its axis through their centres of mass,
            float64 [hinges_per_copy], kg m^2 (the stability bound of the explicit hinge torques).
        hinge_limit_lower: Host copy of the lower limits, float64 [H], rad.
        hinge_limit_upper: Host copy of the upper limits, float64 [H], rad.
        has_added_mass: Whether any body has added mass (then the solver's effective-mass kernels run).
        body_added_mass: Translational added mass, body frame, mat33 [B], kg (None without added mass).
        body_added_inertia: Rotational added mass about the centre of mass, body frame, mat33 [B], kg m^2 (None
            without added mass).
        body_eff_inv_mass: ``(m 1 + A)^-1``, body frame, mat33 [B], 1/kg (None without added mass).
        body_eff_inv_inertia: ``(I + D)^-1``, body frame, mat33 [B], 1/(kg m^2) (None without added mass).
    """

    device: object
    copies: int
    bodies_per_copy: int
    hinges_per_copy: int
    gravity: tuple
    body_q_rest: wp.array
    body_com: wp.array
    body_mass: wp.array
    body_inertia: wp.array
    body_inv_mass: wp.array
    body_inv_inertia: wp.array
    copy_body_mass: np.ndarray
    copy_body_volume: np.ndarray
    copy_body_com: np.ndarray
    hinge_name: tuple
    hinge_parent: wp.array
    hinge_child: wp.array
    hinge_X_p: wp.array
    hinge_X_c: wp.array
    hinge_axis: wp.array
    hinge_lower: wp.array
    hinge_upper: wp.array
    hinge_stiffness: wp.array
    hinge_servo_ke: wp.array
    hinge_damping: wp.array
    hinge_limit_ke: wp.array
    hinge_limit_kd: wp.array
    hinge_inertia: np.ndarray
    hinge_limit_lower: np.ndarray
    hinge_limit_upper: np.ndarray
    has_added_mass: bool = False
    body_added_mass: wp.array | None = None
    body_added_inertia: wp.array | None = None
    body_eff_inv_mass: wp.array | None = None
    body_eff_inv_inertia: wp.array | None = None

    @property
    def body_count(self) -> int:
        """Bodies of all copies ``B``."""
        return self.copies * self.bodies_per_copy

    @property
    def hinge_count(self) -> int:
        """Hinges of all copies ``H``."""
        return self.copies * self.hinges_per_copy

    def state(self) -> State:
        """A new state at the rest pose, at rest, with no twist history and zero hinge multipliers."""
        n, d = self.body_count, self.device
        return State(
            body_q=wp.clone(self.body_q_rest),
            body_qd=wp.zeros(n, dtype=wp.spatial_vector, device=d),
            body_f=wp.zeros(n, dtype=wp.spatial_vector, device=d),
            body_qd_prev=wp.zeros(n, dtype=wp.spatial_vector, device=d),
            body_qd_last=wp.zeros(n, dtype=wp.spatial_vector, device=d),
            hinge_multiplier=wp.zeros(max(self.hinge_count, 1), dtype=wp.spatial_vector, device=d),
        )

    def control(self, command_count: int = 0, *, zero_order_hold: bool = False) -> Control:
        """A new control: every hinge target 0, ``command_count`` commands per copy at 0.5 (relaxed); with
        ``zero_order_hold`` the previous values NaN (held at rest before: the first step kicks by half)."""
        d = self.device
        n, h = max(self.copies * command_count, 1), max(self.hinge_count, 1)
        return Control(
            hinge_target=wp.zeros(h, dtype=float, device=d),
            command=wp.full(n, 0.5, dtype=float, device=d),
            command_count=int(command_count),
            command_prev=wp.full(n, math.nan, dtype=float, device=d) if zero_order_hold else None,
            hinge_target_prev=wp.full(h, math.nan, dtype=float, device=d) if zero_order_hold else None,
        )

    def check_step(self, dt: float) -> None:
        """Raises ValueError if a hinge's explicit spring, damping or end stop is too stiff for the step ``dt`` (s).

        Explicit torques (symplectic Euler) are stable for ``dt sqrt(k / I) < 2``; required is ``<= 1`` and
        ``(drive_kd + limit_kd) dt / I <= 0.5``, with ``I`` the hinge's two bodies' reduced inertia about its axis
        (smaller than what the chain presents: the bound errs on the safe side).
        """
        nh = self.hinges_per_copy
        ke = self.hinge_stiffness.numpy()[:nh].astype(np.float64) + self.hinge_limit_ke.numpy()[:nh]
        kd = self.hinge_limit_kd.numpy()[:nh].astype(np.float64) + self.hinge_damping.numpy()[:nh]
        for j in range(nh):
            inertia = self.hinge_inertia[j]
            if dt * math.sqrt(ke[j] / inertia) > 1.0 or kd[j] * dt / inertia > 0.5:
                k_max = inertia / dt**2
                dt_max = min(math.sqrt(inertia / max(ke[j], 1e-30)), 0.5 * inertia / max(kd[j], 1e-30))
                raise ValueError(
                    f"hinge '{self.hinge_name[j]}': stiffness {ke[j]:.4g} N m/rad (spring + end stop) and damping "
                    f"{kd[j]:.4g} N m s/rad (drive + end stop) are too stiff for the time step {dt:g} s (its bodies' "
                    f"reduced inertia about the hinge is {inertia:.3g} kg m^2): keep the stiffness <= {k_max:.4g} and "
                    f"the damping <= {0.5 * inertia / dt:.4g}, or take a step <= {0.999 * dt_max:.4g} s"
                )


def _reduced_inertia(bodies: list[BodyDef], props: list, hinge: HingeDef) -> float:
    """``1 / (1 / I_p + 1 / I_c)`` of the two bodies' inertias about the hinge axis through their centres of mass:
    a lower bound of the inertia the hinge's relative rotation meets, so a stability bound with it is safe."""
    axis = np.asarray(hinge.axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    inv = 0.0
    for b in (hinge.parent, hinge.child):
        a_body = quat_to_matrix(bodies[b].rotation).T @ axis
        inertia = props[b].inertia
        if bodies[b].added_mass is not None:
            inertia = inertia + np.asarray(bodies[b].added_mass[1], dtype=np.float64)
        inv += 1.0 / float(a_body @ inertia @ a_body)
    return 1.0 / inv


def _check_added_mass(body: BodyDef) -> None:
    try:
        blocks = [np.asarray(m, dtype=np.float64) for m in body.added_mass]
    except (TypeError, ValueError):
        blocks = []
    if len(blocks) != 2 or any(m.shape != (3, 3) or not np.all(np.isfinite(m)) for m in blocks):
        raise ValueError(
            f"body '{body.name}': added_mass must be two finite 3x3 matrices (A, D), got {body.added_mass!r}"
        )
    for label, m in zip(("translational", "rotational"), blocks):
        if not np.allclose(m, m.T, rtol=1e-9, atol=1e-300) or np.linalg.eigvalsh(0.5 * (m + m.T)).min() < 0.0:
            raise ValueError(f"body '{body.name}': the {label} added mass must be symmetric positive semi-definite")


def _added_mass_arrays(bodies: list[BodyDef], props: list, copies: int, device) -> dict:
    """The model's added-mass fields (per body of all copies; float64 inverses, stored float32)."""
    if all(b.added_mass is None for b in bodies):
        return {}
    zero = np.zeros((3, 3))
    trans = np.array([zero if b.added_mass is None else np.asarray(b.added_mass[0], np.float64) for b in bodies])
    rot = np.array([zero if b.added_mass is None else np.asarray(b.added_mass[1], np.float64) for b in bodies])
    inv_mass = np.array([np.linalg.inv(p.mass * np.eye(3) + a) for p, a in zip(props, trans)])
    inv_inertia = np.array([np.linalg.inv(p.inertia + d) for p, d in zip(props, rot)])

    def mats(values):
        return wp.array(np.tile(values, (copies, 1, 1)).astype(np.float32), dtype=wp.mat33, device=device)

    return dict(
        has_added_mass=True,
        body_added_mass=mats(trans),
        body_added_inertia=mats(rot),
        body_eff_inv_mass=mats(inv_mass),
        body_eff_inv_inertia=mats(inv_inertia),
    )


def _validate(bodies: list[BodyDef], hinges: list[HingeDef], copies) -> None:
    if not isinstance(copies, (int, np.integer)) or isinstance(copies, bool) or copies < 1:
        raise ValueError(f"copies must be a positive integer, got {copies!r}")
    if not bodies:
        raise ValueError("bodies must hold at least one body")
    for b in bodies:
        if b.added_mass is not None:
            _check_added_mass(b)
    children = [h.child for h in hinges]
    if len(set(children)) != len(children) or 0 in children:
        raise ValueError("hinges: every body but the root (body 0) may be the child of at most one hinge")
    for h in hinges:
        for field in ("drive_ke", "drive_kd", "limit_ke", "limit_kd"):
            value = getattr(h, field)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"hinge '{h.name}': {field} must be a non-negative finite number, got {value!r}")


def build_model(bodies: list[BodyDef], hinges: list[HingeDef], *, copies: int = 1, device=None) -> Model:
    """Builds ``copies`` identical articulated animats in one model (body 0 is each copy's free root).

    Args:
        bodies: The bodies of one animat.
        hinges: Its hinges; each hinge's child must be a body that no other hinge has as child.
        copies: Number of replicated animats (>= 1).
        device: Warp device (default: Warp's default device).
    """
    _validate(bodies, hinges, copies)
    copies = int(copies)
    device = wp.get_device(device)
    art = backend.build_articulation(bodies, hinges, copies=copies, device=device)
    nh, nb = len(hinges), len(bodies)
    idx = np.arange(copies)[:, None]

    def per_hinge(values, dtype=np.float32):
        return np.tile(np.asarray(values, dtype=np.float64), copies).astype(dtype)

    def f32(values):
        return wp.array(per_hinge(values), dtype=float, device=device)

    lower = per_hinge([h.limit_lower for h in hinges], np.float64)
    upper = per_hinge([h.limit_upper for h in hinges], np.float64)
    return Model(
        device=device,
        copies=copies,
        bodies_per_copy=nb,
        hinges_per_copy=nh,
        gravity=art.gravity,
        body_q_rest=art.body_q,
        body_com=art.body_com,
        body_mass=art.body_mass,
        body_inertia=art.body_inertia,
        body_inv_mass=art.body_inv_mass,
        body_inv_inertia=art.body_inv_inertia,
        copy_body_mass=np.array([p.mass for p in art.props]),
        copy_body_volume=np.array([p.volume for p in art.props]),
        copy_body_com=np.array([p.com for p in art.props]),
        hinge_name=tuple(h.name for h in hinges),
        hinge_parent=wp.array(
            (np.array([h.parent for h in hinges], dtype=np.int32)[None, :] + nb * idx).ravel(), dtype=wp.int32,
            device=device,
        ),
        hinge_child=wp.array(
            (np.array([h.child for h in hinges], dtype=np.int32)[None, :] + nb * idx).ravel(), dtype=wp.int32,
            device=device,
        ),
        hinge_X_p=wp.array(art.hinge_X_p * copies, dtype=wp.transform, device=device),
        hinge_X_c=wp.array(art.hinge_X_c * copies, dtype=wp.transform, device=device),
        hinge_axis=wp.array(art.hinge_axis * copies, dtype=wp.vec3, device=device),
        hinge_lower=wp.array(lower.astype(np.float32), dtype=float, device=device),
        hinge_upper=wp.array(upper.astype(np.float32), dtype=float, device=device),
        hinge_stiffness=f32([0.0 if h.servo else h.drive_ke for h in hinges]),
        hinge_servo_ke=f32([h.drive_ke if h.servo else 0.0 for h in hinges]),
        hinge_damping=f32([h.drive_kd for h in hinges]),
        hinge_limit_ke=f32([h.limit_ke for h in hinges]),
        hinge_limit_kd=f32([h.limit_kd for h in hinges]),
        hinge_inertia=np.array([_reduced_inertia(bodies, art.props, h) for h in hinges]),
        hinge_limit_lower=lower,
        hinge_limit_upper=upper,
        **_added_mass_arrays(bodies, art.props, copies, device),
    )
