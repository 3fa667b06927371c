"""Muscles and direct joint drives on the host: definitions, validation, device arrays and launchers.

Units. The paper's elastic-spring parameters ``k = 20.0``, ``b = 0.1``, ``sigma = 0.5`` are read as SI: ``k`` in N/m,
``b`` in N s/m, ``sigma`` dimensionless. For the viscoelastic muscle (eq. 8, ``F = u - k u x - b u dx/dt``) ``u`` is a
force, so ``k`` is in 1/m and ``b`` in s/m; ``U`` (``max_force``) is in N.

Commands. Each copy has ``command_count`` commands ``s`` in [0, 1] (the network's sigmoid outputs). A spring pair
maps its command to ``z = 2 s - 1`` in (-1, 1), so that it can bend its joint both ways (``s = 0.5`` is relaxed); a
viscoelastic muscle uses ``z = s``; a direct drive's target angle is ``lower + s (upper - lower)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels import impacts as impact_kernels
from .kernels import muscles as muscle_kernels
from .placeholders import placeholder
from .scene.spec import MUSCLE_KINDS
from .scene.spec import AttachmentSpec as Attachment
from .scene.spec import MuscleSpec as MuscleDef
from .transforms import quat_rotate

# ``Attachment`` and ``MuscleDef`` are the scene's classes (one definition each): the simulator takes them with body
# indices where a scene file names bodies.
__all__ = [
    "Attachment",
    "DriveArrays",
    "DriveDef",
    "MuscleArrays",
    "MuscleDef",
    "eval_drive_targets",
    "eval_muscles",
    "moment_arm",
    "path_lengths",
    "validate_muscles",
]


def _tree_path(parent: list[int], a: int, b: int) -> list[int]:
    """Bodies on the kinematic-tree path from ``a`` to ``b`` (both included)."""

    def to_root(x):
        out = [x]
        while parent[out[-1]] >= 0:
            out.append(parent[out[-1]])
        return out

    ra, rb = to_root(a), to_root(b)
    common = next((x for x in ra if x in rb), None)
    if common is None:  # separate free bodies: no chain between them but the two branches
        return ra + list(reversed(rb))
    return ra[: ra.index(common) + 1] + list(reversed(rb[: rb.index(common)]))


def validate_muscles(muscles: list[MuscleDef], *, body_count: int, parent: list[int], command_count: int) -> None:
    """Raises ValueError naming the muscle and the field for any inconsistent definition.

    Args:
        muscles: Muscles of one animat.
        body_count: Bodies of one animat.
        parent: Parent body per body in the kinematic tree (-1 for the root).
        command_count: Commands per animat.
    """
    names = set()
    for m in muscles:
        where = f"muscle '{m.name}'"
        if m.name in names:
            raise ValueError(f"{where}: name is used twice")
        names.add(m.name)
        if m.kind not in MUSCLE_KINDS:
            raise ValueError(f"{where}: kind must be one of {sorted(MUSCLE_KINDS)}, got {m.kind!r}")
        if len(m.path) < 2:
            raise ValueError(f"{where}: path needs an origin and an insertion (>= 2 attachments), got {len(m.path)}")
        for i, att in enumerate(m.path):
            if not isinstance(att.body, (int, np.integer)) or not 0 <= att.body < body_count:
                raise ValueError(f"{where}: path[{i}].body {att.body!r} does not exist (bodies 0..{body_count - 1})")
            p = np.asarray(att.point, dtype=np.float64)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{where}: path[{i}].point must be 3 finite numbers, got {att.point!r}")
        chain = _tree_path(parent, m.path[0].body, m.path[-1].body)
        for i, att in enumerate(m.path[1:-1], start=1):
            if att.body not in chain:
                raise ValueError(
                    f"{where}: via point path[{i}] is on body {att.body}, which is not between origin (body "
                    f"{m.path[0].body}) and insertion (body {m.path[-1].body}) in the chain {chain}"
                )
        if not isinstance(m.command, (int, np.integer)) or not 0 <= m.command < command_count:
            raise ValueError(f"{where}: command {m.command!r} must be an output index in 0..{command_count - 1}")
        for name in ("stiffness", "damping", "max_force"):
            value = getattr(m, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{where}: {name} must be a non-negative finite number, got {value!r}")
        if m.rest_length is not None and (not math.isfinite(m.rest_length) or m.rest_length <= 0.0):
            raise ValueError(f"{where}: rest_length must be positive (m) or omitted, got {m.rest_length!r}")
        s = m.rest_length_scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0.0:
            raise ValueError(f"{where}: rest_length_scale must be a positive finite number, got {s!r}")
        c = m.tension_limit
        if c is not None:
            if m.kind != "viscoelastic":
                raise ValueError(f"{where}: tension_limit applies to viscoelastic muscles only: remove it")
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or c < 1.0:
                raise ValueError(
                    f"{where}: tension_limit must be a finite number >= 1 (a multiple of the contracting force) or "
                    f"omitted (no limit), got {c!r}"
                )
        if m.kind == "spring":
            if not (isinstance(m.sigma, (int, float)) and 0.0 <= m.sigma < 1.0):
                raise ValueError(f"{where}: sigma must be in [0, 1), got {m.sigma!r}")
            if m.side not in (1, -1):
                raise ValueError(f"{where}: side must be +1 (active) or -1 (passive), got {m.side!r}")


def path_lengths(muscles: list[MuscleDef], body_q: np.ndarray) -> np.ndarray:
    """Path length of each muscle (m) for body transforms ``body_q`` [B, 7] (p, quat xyzw) of one animat."""
    out = []
    for m in muscles:
        pts = [
            body_q[a.body, :3] + quat_rotate(body_q[a.body, 3:], np.asarray(a.point, dtype=np.float64)) for a in m.path
        ]
        out.append(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts)))
    return np.array(out)


@dataclass
class MuscleArrays:
    """Every muscle of every copy on the device (muscle ``c * muscles_per_copy + m``).

    Attributes:
        muscle_kind: 0 spring, 1 viscoelastic, int32 [M].
        muscle_point_start: First path point, int32 [M].
        muscle_point_count: Path points, int32 [M].
        point_body: Body per path point (global index), int32 [P].
        point_local: Path point in its body's frame, vec3 [P], m.
        muscle_rest_length: ``L(0)``, float32 [M], m.
        muscle_stiffness: ``k``, float32 [M].
        muscle_damping: ``b``, float32 [M].
        muscle_sigma: ``sigma`` (springs), float32 [M].
        muscle_side: +1 active / -1 passive (springs), float32 [M].
        muscle_max_force: ``U`` (viscoelastic), float32 [M], N.
        muscle_tension_limit: Largest tension over ``u`` (viscoelastic), float32 [M], dimensionless; 0: none.
        muscle_command_index: Global command index, int32 [M].
        muscle_length: Path length at the last evaluation, float32 [M], m.
        muscle_velocity: Its rate of change, float32 [M], m/s.
        muscle_force: Tension, float32 [M], N (positive pulls).
        muscle_count: ``M``, muscles of all copies.
        muscles_per_copy: Muscles of one animat.
        rest_length_host: One animat's natural lengths before rounding to float32, float64 [muscles_per_copy], m
            (per-copy parameters scale these, as a scene with those parameters would).
    """

    muscle_kind: wp.array
    muscle_point_start: wp.array
    muscle_point_count: wp.array
    point_body: wp.array
    point_local: wp.array
    muscle_rest_length: wp.array
    muscle_stiffness: wp.array
    muscle_damping: wp.array
    muscle_sigma: wp.array
    muscle_side: wp.array
    muscle_max_force: wp.array
    muscle_tension_limit: wp.array
    muscle_command_index: wp.array
    muscle_length: wp.array
    muscle_velocity: wp.array
    muscle_force: wp.array
    muscle_count: int
    muscles_per_copy: int
    rest_length_host: np.ndarray

    @classmethod
    def build(
        cls,
        muscles: list[MuscleDef],
        *,
        rest_body_q: np.ndarray,
        copies: int,
        bodies_per_copy: int,
        commands_per_copy: int,
        device=None,
    ) -> MuscleArrays:
        """Tiles one animat's muscles over ``copies``; ``rest_body_q`` [B, 7] sets lengths left as None."""
        rest = path_lengths(muscles, rest_body_q)
        rest = np.array(
            [(r if m.rest_length is None else m.rest_length) * m.rest_length_scale for m, r in zip(muscles, rest)],
            dtype=np.float64,
        )
        per = len(muscles)
        counts = np.array([len(m.path) for m in muscles], dtype=np.int32)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32) if per else np.zeros(0, np.int32)
        pts_per = int(counts.sum())
        body = np.array([a.body for m in muscles for a in m.path], dtype=np.int32)
        local = np.array([a.point for m in muscles for a in m.path], dtype=np.float32).reshape(-1, 3)
        c = np.arange(copies, dtype=np.int32)[:, None]

        def f32(values):
            return wp.array(np.tile(np.asarray(values, dtype=np.float32), copies), dtype=float, device=device)

        def i32(values, step):
            v = np.asarray(values, dtype=np.int32).reshape(1, -1)
            return wp.array((v + step * c).ravel(), dtype=wp.int32, device=device)

        n = per * copies
        return cls(
            muscle_kind=i32([MUSCLE_KINDS[m.kind] for m in muscles], 0),
            muscle_point_start=i32(starts, pts_per),
            muscle_point_count=i32(counts, 0),
            point_body=i32(body, bodies_per_copy),
            point_local=wp.array(np.tile(local, (copies, 1)), dtype=wp.vec3, device=device),
            muscle_rest_length=f32(rest),
            muscle_stiffness=f32([m.stiffness for m in muscles]),
            muscle_damping=f32([m.damping for m in muscles]),
            muscle_sigma=f32([m.sigma for m in muscles]),
            muscle_side=f32([float(m.side) for m in muscles]),
            muscle_max_force=f32([m.max_force for m in muscles]),
            muscle_tension_limit=f32([m.tension_limit or 0.0 for m in muscles]),
            muscle_command_index=i32([m.command for m in muscles], commands_per_copy),
            muscle_length=wp.zeros(n, dtype=float, device=device),
            muscle_velocity=wp.zeros(n, dtype=float, device=device),
            muscle_force=wp.zeros(n, dtype=float, device=device),
            muscle_count=n,
            muscles_per_copy=per,
            rest_length_host=rest,
        )


def eval_muscles(
    muscles: MuscleArrays,
    body_q: wp.array,
    body_qd: wp.array,
    body_com: wp.array,
    command: wp.array,
    body_f: wp.array,
    *,
    command_prev: wp.array | None = None,
    mask: wp.array | None = None,
    record: bool = False,
) -> list | None:
    """Adds every muscle's pull to ``body_f`` and records lengths, velocities and tensions.

    With ``command_prev`` (the commands of the last step, a zero-order hold) a muscle whose command changed pulls
    with the mean of its tensions under both, one whose previous command is NaN with half its tension.

    With ``mask`` (int32 [copies], the copies to compute, then -1: ``ImpactSplit.copy_list``) only the listed
    copies are computed (the substeps of refined impacts). With ``record`` the launch is returned as a
    ``wp.Launch`` (not run) for replay with ``.launch()``.
    """
    if muscles.muscle_count == 0:
        return [] if record else None
    if mask is None:
        kernel, mask = muscle_kernels.eval_muscles, placeholder(wp.int32, body_f.device)
    else:
        kernel = impact_kernels.eval_muscles_masked
    launch = wp.launch(
        kernel,
        dim=muscles.muscle_count // muscles.muscles_per_copy,
        inputs=[
            body_q,
            body_qd,
            body_com,
            muscles.muscle_kind,
            muscles.muscle_point_start,
            muscles.muscle_point_count,
            muscles.point_body,
            muscles.point_local,
            muscles.muscle_rest_length,
            muscles.muscle_stiffness,
            muscles.muscle_damping,
            muscles.muscle_sigma,
            muscles.muscle_side,
            muscles.muscle_max_force,
            muscles.muscle_tension_limit,
            muscles.muscle_command_index,
            command,
            command if command_prev is None else command_prev,
            muscles.muscles_per_copy,
            mask,
        ],
        outputs=[muscles.muscle_length, muscles.muscle_velocity, muscles.muscle_force, body_f],
        device=body_f.device,
        record_cmd=record,
    )
    return [launch] if record else None


@dataclass(frozen=True)
class DriveDef:
    """A hinge driven directly to a target angle (the paper's baseline fish).

    Attributes:
        hinge: Hinge index within one animat.
        command: Index of the command (network output) that sets the target.
    """

    hinge: int
    command: int


@dataclass
class DriveArrays:
    """Directly driven hinges of every copy.

    Attributes:
        drive_command_index: Global command index, int32 [D].
        drive_lower: Lower limit of the hinge, float32 [D], rad.
        drive_upper: Upper limit of the hinge, float32 [D], rad.
        drive_hinge: Global hinge index, int32 [D].
        drive_count: ``D``.
    """

    drive_command_index: wp.array
    drive_lower: wp.array
    drive_upper: wp.array
    drive_hinge: wp.array
    drive_count: int

    @classmethod
    def build(cls, drives: list[DriveDef], model, *, commands_per_copy: int, device=None) -> DriveArrays:
        """Tiles one animat's drives over the copies of ``model`` (a :class:`warp_animats.physics.Model`)."""
        copies, nh = model.copies, model.hinges_per_copy
        h = np.array([d.hinge for d in drives], dtype=np.int64)
        glob = (h[None, :] + nh * np.arange(copies)[:, None]).ravel()
        cmd = (
            np.array([d.command for d in drives], dtype=np.int64)[None, :]
            + commands_per_copy * np.arange(copies)[:, None]
        ).ravel()
        return cls(
            drive_command_index=wp.array(cmd.astype(np.int32), dtype=wp.int32, device=device),
            drive_lower=wp.array(model.hinge_limit_lower[glob].astype(np.float32), dtype=float, device=device),
            drive_upper=wp.array(model.hinge_limit_upper[glob].astype(np.float32), dtype=float, device=device),
            drive_hinge=wp.array(glob.astype(np.int32), dtype=wp.int32, device=device),
            drive_count=int(glob.shape[0]),
        )


def eval_drive_targets(drives: DriveArrays, command: wp.array, hinge_target: wp.array, *, record: bool = False):
    """Writes each driven hinge's target angle (rad) into ``hinge_target`` (``record``: returns the launches, in a
    list, not run, for replay)."""
    if drives.drive_count == 0:
        return []
    launch = wp.launch(
        muscle_kernels.eval_drive_targets,
        dim=drives.drive_count,
        inputs=[command, drives.drive_command_index, drives.drive_lower, drives.drive_upper, drives.drive_hinge],
        outputs=[hinge_target],
        device=hinge_target.device,
        record_cmd=record,
    )
    return [launch] if record else []


def moment_arm(scene, muscle: str, joint: str, angle_deg: float) -> float:
    """Torque per newton of tension (m) that ``muscle`` exerts about ``joint`` with that joint at ``angle_deg``.

    Kinematics of the scene's rest pose with only ``joint`` turned: the bodies distal to it are rotated by
    ``angle_deg`` about its axis through its anchor (a positive angle is the scene's positive joint angle, flexion
    for the frog). Every path segment between a proximal and a distal body pulls its distal end toward its other
    end; the arm is the sum of those unit forces' moments about the axis. Positive: the muscle turns the joint toward
    positive angles.

    Args:
        scene: A loaded scene (``warp_animats.scene.Scene``).
        muscle: Name of one of its muscles.
        joint: Name of one of its joints.
        angle_deg: Angle of that joint, degrees.
    """
    bodies = {b.name: b for b in scene.bodies}
    j = next((x for x in scene.joints if x.name == joint), None)
    m = next((x for x in scene.muscles if x.name == muscle), None)
    if j is None or m is None:
        missing = f"joint '{joint}'" if j is None else f"muscle '{muscle}'"
        raise ValueError(f"scene '{scene.name}' has no {missing}")
    distal = {j.child}
    grown = True
    while grown:
        grown = False
        for other in scene.joints:
            if other.parent in distal and other.child not in distal:
                distal.add(other.child)
                grown = True
    anchor = np.asarray(j.anchor, dtype=np.float64)
    axis = np.asarray(j.axis, dtype=np.float64) / np.linalg.norm(j.axis)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = math.radians(angle_deg)
    turn = np.eye(3) + math.sin(a) * k + (1.0 - math.cos(a)) * (k @ k)
    points = []
    for at in m.path:
        b = bodies[at.body]
        p = np.asarray(b.position, dtype=np.float64) + quat_rotate(
            np.asarray(b.quaternion, dtype=np.float64), np.asarray(at.point, dtype=np.float64)
        )
        points.append(anchor + turn @ (p - anchor) if at.body in distal else p)
    arm = 0.0
    for i in range(len(points) - 1):
        a_in, b_in = m.path[i].body in distal, m.path[i + 1].body in distal
        if a_in == b_in:
            continue
        tip, base = (points[i + 1], points[i]) if b_in else (points[i], points[i + 1])
        u = (base - tip) / np.linalg.norm(base - tip)
        arm += float(np.cross(tip - anchor, u) @ axis)
    return arm
