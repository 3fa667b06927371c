"""A deterministic synthetic rollout (geometry + recording) with analytic body transforms, for export/figure tests.

Three plates (boxes) in a chain along -x, joined by two hinges about their z axes, swim along +x in water towards a
light. The root translates, heaves and yaws/pitches with sines; the hinge angles are travelling sines, so every body
transform is known in closed form. One spring pair spans hinge 0 (both on command 0) and one viscoelastic muscle
runs from body 0 over a via point on body 1 to body 2 (command 1). Two eyes sit at the front of body 0.
"""

from __future__ import annotations

import itertools

import numpy as np

from warp_animats import mesh
from warp_animats.recording import AnimatGeometry, BodyGeometry, EyeGeometry, MuscleGeometry, Recording

#: Plate size (x, y, z), m.
PLATE = (0.2, 0.08, 0.02)
#: Light position, m.
LIGHT = (2.0, 0.4, -0.1)
#: Water surface height, m.
SURFACE = 0.3
#: Control interval, s.
DT = 0.05


def quat_axis_angle(axis, angle) -> np.ndarray:
    """Quaternions (x, y, z, w) for rotations by ``angle`` [...] about a fixed unit ``axis``."""
    angle = np.asarray(angle, dtype=np.float64)
    s, c = np.sin(0.5 * angle), np.cos(0.5 * angle)
    return np.concatenate([np.multiply.outer(s, np.asarray(axis, dtype=np.float64)), c[..., None]], axis=-1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (x, y, z, w), broadcasting."""
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, -1, keepdims=True)], -1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates vectors ``v`` by quaternions ``q`` (x, y, z, w), broadcasting."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def make_geometry(*, scene: str = "synthetic_fish", segments: int = 4) -> AnimatGeometry:
    """The synthetic animat's geometry (3 boxes, 3 muscles, 2 eyes, a light and a water surface)."""
    bodies = []
    for i in range(3):
        m = mesh.box(PLATE, segments=segments)
        bodies.append(BodyGeometry(name=f"plate_{i}", vertices=np.asarray(m.vertices), faces=np.asarray(m.faces)))
    hx, hy = 0.5 * PLATE[0], 0.5 * PLATE[1]
    muscles = (
        MuscleGeometry("spring_left", "spring", ((0, (-0.5 * hx, hy, 0.0)), (1, (0.5 * hx, hy, 0.0))), 0),
        MuscleGeometry("spring_right", "spring", ((0, (-0.5 * hx, -hy, 0.0)), (1, (0.5 * hx, -hy, 0.0))), 0),
        MuscleGeometry(
            "visco_tail",
            "viscoelastic",
            ((0, (0.0, -hy, 0.01)), (1, (0.0, -hy, 0.01)), (2, (0.5 * hx, -hy, 0.01))),
            1,
        ),
    )
    eyes = tuple(
        EyeGeometry(f"eye_{side}", 0, (hx, s * 0.5 * hy, 0.01), (np.cos(0.3), s * np.sin(0.3), 0.0))
        for side, s in (("left", 1.0), ("right", -1.0))
    )
    return AnimatGeometry(
        scene=scene,
        bodies=tuple(bodies),
        hinge_names=("hinge_0", "hinge_1"),
        muscles=muscles,
        eyes=eyes,
        light=LIGHT,
        start=(0.0, 0.0, 0.0),
        surface_height=SURFACE,
        hinge_limits=np.array([[-0.8, 0.8], [-0.8, 0.8]]),
        command_names=("spring_pair", "visco_tail"),
    )


def body_transforms(t: np.ndarray, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Analytic body transforms [T, 3, 7] and hinge angles [T, 2] of one copy at times ``t`` [T]."""
    w = 2.0 * np.pi * 1.5
    yaw = 0.3 * np.sin(w * t + phase)
    pitch = 0.1 * np.sin(0.5 * w * t)
    hinge = np.stack([0.5 * np.sin(w * t - 0.8 + phase), 0.6 * np.sin(w * t - 1.6 + phase)], axis=1)
    root_p = np.stack([0.4 * t, 0.05 * np.sin(w * t + phase), -0.05 + 0.02 * np.sin(0.5 * w * t)], axis=1)
    z = np.array([0.0, 0.0, 1.0])
    q = [quat_mul(quat_axis_angle(z, yaw), quat_axis_angle((0.0, 1.0, 0.0), pitch))]
    p = [root_p]
    half = np.array([0.5 * PLATE[0], 0.0, 0.0])
    for h in range(2):  # hinge h joins the rear end of body h to the front end of body h + 1
        q.append(quat_mul(q[-1], quat_axis_angle(z, hinge[:, h])))
        p.append(p[-1] - quat_rotate(q[-2], half) - quat_rotate(q[-1], half))
    return np.concatenate([np.stack(p, 1), np.stack(q, 1)], axis=-1), hinge


def muscle_lengths(geometry: AnimatGeometry, body_q: np.ndarray) -> np.ndarray:
    """Path lengths [..., M] of every muscle for body transforms [..., B, 7]."""
    out = []
    for m in geometry.muscles:
        pts = [body_q[..., b, :3] + quat_rotate(body_q[..., b, 3:], np.asarray(x)) for b, x in m.path]
        out.append(sum(np.linalg.norm(b - a, axis=-1) for a, b in itertools.pairwise(pts)))
    return np.stack(out, axis=-1)


def make_recording(geometry: AnimatGeometry | None = None, *, steps: int = 20, copies=(0, 3)) -> Recording:
    """A recording of ``len(copies)`` copies over ``steps`` samples (copy ``r`` is phase-shifted by ``r``)."""
    geometry = make_geometry() if geometry is None else geometry
    t = DT * np.arange(steps)
    per_copy = [body_transforms(t, phase=float(r)) for r in range(len(copies))]
    body_q = np.stack([bq for bq, _ in per_copy], axis=1)
    hinge_q = np.stack([hq for _, hq in per_copy], axis=1)
    w = 2.0 * np.pi * 1.5
    phases = np.arange(len(copies))[None, :]
    command = np.stack(
        [0.5 + 0.5 * np.sin(w * t[:, None] + phases), 0.5 + 0.4 * np.cos(w * t[:, None] + phases)], axis=-1
    )
    length = muscle_lengths(geometry, body_q)
    force = 20.0 * np.clip(length - length[:1], 0.0, None) + command[..., [0, 0, 1]]
    eye_angles = np.stack([0.2 * np.sin(w * t[:, None] + phases), -0.2 * np.sin(w * t[:, None] + phases)], axis=-1)
    position = body_q[:, :, 0, :3].copy()
    distance = np.linalg.norm(position - np.asarray(geometry.light), axis=-1)
    return Recording(
        copies=np.asarray(copies, dtype=np.int64),
        time=t,
        body_q=body_q,
        hinge_q=hinge_q,
        command=command,
        muscle_length=length,
        muscle_force=force,
        sensors=np.concatenate([eye_angles, hinge_q], axis=-1),
        position=position,
        distance=distance,
        fitness=distance.sum(axis=0),
        meta={"scene": geometry.scene, "seed": 7, "generation": 3},
    )


def make_log_rows(generations: int = 30) -> list[dict]:
    """Rows like the run's log.csv (minimised fitness), with delta coding at generations 12 and 24."""
    rng = np.random.default_rng(5)
    rows, best_so_far = [], np.inf
    for g in range(1, generations + 1):
        best = 30.0 * np.exp(-g / 12.0) + 2.0 + rng.uniform(0.0, 1.5)
        mean = best + 8.0 + rng.uniform(0.0, 3.0)
        best_so_far = min(best_so_far, best)
        rows.append(
            {
                "generation": g,
                "best": best,
                "mean": mean,
                "worst": mean + 10.0,
                "best_so_far": best_so_far,
                "delta_coding": g in (12, 24),
            }
        )
    return rows
