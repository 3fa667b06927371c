"""Building an animat from a scene: bodies, hinges, muscles, drives and eyes of N copies in one world."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from . import added_mass
from . import mesh as meshlib
from .kernels import controller as controller_kernels
from .kernels import sensors as sensor_kernels
from .muscles import Attachment, DriveDef
from .network import NetworkShape
from .physics import BodyDef, HingeDef, SolverConfig
from .recording import AnimatGeometry, BodyGeometry, EyeGeometry, MuscleGeometry
from .scene import Scene
from .transforms import quat_rotate
from .world import World


def body_mesh(scene: Scene, index: int):
    """The closed triangle mesh of a scene body, in its body frame."""
    b = scene.bodies[index]
    if b.shape == "box":
        return meshlib.box(b.size, segments=scene.simulation.mesh_segments)
    return meshlib.ellipsoid(b.size, subdivisions=scene.simulation.ellipsoid_subdivisions)


def _added_mass(scene: Scene, body) -> tuple | None:
    """A scene body's added mass ``(A, D)`` as nested tuples (body frame, kg and kg m^2), None with it off."""
    scale = scene.water.added_mass
    if scale == 0.0:
        return None
    blocks = added_mass.body_added_mass(body.shape, body.size, scene.water.density)
    return tuple(tuple(tuple(float(scale * x) for x in row) for row in m) for m in blocks)


def scene_definitions(scene: Scene):
    """The scene as simulator definitions: (bodies, hinges, muscles, drives)."""
    meshes = [body_mesh(scene, i) for i in range(len(scene.bodies))]
    bodies = [
        BodyDef(b.name, m, b.density, position=b.position, rotation=b.quaternion, added_mass=_added_mass(scene, b))
        for b, m in zip(scene.bodies, meshes)
    ]
    index = {b.name: i for i, b in enumerate(scene.bodies)}
    compliant = {d.joint for d in scene.drives if d.model == "compliant"}
    hinges = [
        HingeDef(
            j.name,
            index[j.parent],
            index[j.child],
            anchor=j.anchor,
            axis=j.axis,
            limit_lower=math.radians(j.limits_deg[0]),
            limit_upper=math.radians(j.limits_deg[1]),
            drive_ke=j.stiffness,
            drive_kd=j.damping,
            limit_ke=j.limit_stiffness,
            limit_kd=j.limit_damping,
            servo=j.name in compliant,
        )
        for j in scene.joints
    ]
    muscles = [
        dataclasses.replace(m, path=tuple(Attachment(index[a.body], a.point) for a in m.path)) for m in scene.muscles
    ]
    joint_index = {j.name: i for i, j in enumerate(scene.joints)}
    drives = [DriveDef(joint_index[d.joint], d.command) for d in scene.drives]
    return bodies, hinges, muscles, drives


def scene_tip(scene: Scene) -> tuple[int, tuple]:
    """The body index and the point in its frame (m) whose sideways excursion the swim kinematics measure.

    ``[analysis] tip_body`` / ``tip_point`` where given; by default the body whose rest-pose centre is farthest from
    the first body's (the first listed of equals) and the end of its longest axis (a box's half size, an
    ellipsoid's semi-axis) farther from the first body's centre in the rest pose (the first of equals, the + end).
    """
    a = scene.analysis
    centres = np.array([b.position for b in scene.bodies], dtype=np.float64)
    far = np.linalg.norm(centres - centres[0], axis=1)
    body = scene.body_index(a.tip_body) if a.tip_body is not None else int(np.argmax(far))
    if a.tip_point is not None:
        return body, tuple(float(x) for x in a.tip_point)
    b = scene.bodies[body]
    axis = int(np.argmax(b.size))
    half = (0.5 if b.shape == "box" else 1.0) * b.size[axis]
    ends = [np.eye(3)[axis] * half, -np.eye(3)[axis] * half]
    reach = [np.linalg.norm(centres[body] + quat_rotate(np.array(b.quaternion), e) - centres[0]) for e in ends]
    return body, tuple(float(x) + 0.0 for x in ends[int(reach[1] > reach[0] + 1e-12)])


class Animat:
    """``copies`` copies of a scene's animat in one world, with their eyes and the network's input wiring.

    Attributes:
        scene: The scene.
        world: The simulated world (bodies, hinges, water, muscles, drives).
        shape: The network shape the scene declares.
        eye_angle: Eye readings, rad, float32 [copies * eyes].
        eye_intensity: Eye readings in (0, 1], float32 [copies * eyes].
        light: Light position per copy, vec3 [copies].
    """

    def __init__(self, scene: Scene, *, copies: int = 1, device=None):
        self.scene = scene
        bodies, hinges, muscles, drives = scene_definitions(scene)
        self._bodies = bodies
        self.world = World(
            bodies,
            hinges,
            water=scene.water,
            copies=copies,
            muscles=muscles,
            drives=drives,
            command_count=scene.n_outputs,
            device=device,
            zero_order_hold=True,  # the network's outputs hold over a control step
            solver=SolverConfig(
                iterations=scene.simulation.joint_iterations,
                solver=scene.simulation.joint_solver,
                impacts=scene.simulation.impacts,
                impact_substeps=scene.simulation.impact_substeps,
            ),
        )
        self.device = self.world.device
        self.copies = copies
        self.shape = NetworkShape(scene.n_inputs, scene.controller.hidden, scene.n_outputs)
        index = {b.name: i for i, b in enumerate(scene.bodies)}
        ne = len(scene.sensors)
        nb = len(scene.bodies)
        c = np.arange(copies, dtype=np.int32)
        eye_body = np.array([index[s.body] for s in scene.sensors], dtype=np.int32)
        directions = np.array([s.direction for s in scene.sensors], dtype=np.float64).reshape(-1, 3)
        directions /= np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-300)

        def tile(a, dtype):
            return wp.array(np.tile(np.asarray(a, dtype=np.float32), (copies, 1)), dtype=dtype, device=self.device)

        self.eye_count = ne * copies
        self.eye_body = wp.array((eye_body[None, :] + nb * c[:, None]).ravel(), dtype=wp.int32, device=self.device)
        self.eye_point = tile(np.array([s.point for s in scene.sensors]).reshape(-1, 3), wp.vec3)
        self.eye_direction = tile(directions, wp.vec3)
        self.eye_ref_distance = wp.array(
            np.tile([s.intensity_distance for s in scene.sensors], copies), dtype=float, device=self.device
        )
        self.eye_copy = wp.array(np.repeat(c, ne), dtype=wp.int32, device=self.device)
        self.eye_angle = wp.zeros(max(self.eye_count, 1), dtype=float, device=self.device)
        self.eye_intensity = wp.zeros(max(self.eye_count, 1), dtype=float, device=self.device)
        self.light = wp.array(
            np.tile(np.asarray(scene.light, np.float32), (copies, 1)), dtype=wp.vec3, device=self.device
        )
        self._input_wiring()

    def _input_wiring(self):
        scene = self.scene
        sensors = {s.name: i for i, s in enumerate(scene.sensors)}
        joints = {j.name: i for i, j in enumerate(scene.joints)}
        kind, source, offset, scale = [], [], [], []
        for name in scene.controller.inputs:
            base, _, what = name.partition(".")
            if what == "angle":
                kind.append(0), source.append(sensors[base]), offset.append(0.0), scale.append(1.0 / math.pi)
            elif what == "intensity":
                kind.append(1), source.append(sensors[base]), offset.append(0.0), scale.append(1.0)
            else:
                lo, hi = (math.radians(v) for v in scene.joints[joints[name]].limits_deg)
                kind.append(2), source.append(joints[name])
                offset.append(0.5 * (lo + hi)), scale.append(2.0 / (hi - lo) if hi > lo else 0.0)
        d = self.device
        self.input_kind = wp.array(np.array(kind, np.int32), dtype=wp.int32, device=d)
        self.input_source = wp.array(np.array(source, np.int32), dtype=wp.int32, device=d)
        self.input_offset = wp.array(np.array(offset, np.float32), dtype=float, device=d)
        self.input_scale = wp.array(np.array(scale, np.float32), dtype=float, device=d)

    def eval_eyes(self, body_q: wp.array, *, record: bool = False):
        """Fills :attr:`eye_angle` and :attr:`eye_intensity` for ``body_q`` (``record``: returns the launches, in a
        list, not run, for replay)."""
        if self.eye_count == 0:
            return []
        launch = wp.launch(
            sensor_kernels.eval_eyes,
            dim=self.eye_count,
            inputs=[
                body_q,
                self.eye_body,
                self.eye_point,
                self.eye_direction,
                self.eye_ref_distance,
                self.eye_copy,
                self.light,
            ],
            outputs=[self.eye_angle, self.eye_intensity],
            device=self.device,
            record_cmd=record,
        )
        return [launch] if record else []

    def eval_inputs(self, sensors: wp.array, x: wp.array, *, record: bool = False):
        """Network inputs of every copy from the current eyes and hinge angles: raw ``sensors`` and scaled ``x``
        (``record``: returns the launches, in a list, not run, for replay)."""
        w = self.world
        launch = wp.launch(
            controller_kernels.eval_inputs,
            dim=(self.copies, self.shape.n_inputs),
            inputs=[
                self.eye_angle,
                self.eye_intensity,
                w.hinge_q,
                self.input_kind,
                self.input_source,
                self.input_offset,
                self.input_scale,
                len(self.scene.sensors),
                w.model.hinges_per_copy,
            ],
            outputs=[sensors, x],
            device=self.device,
            record_cmd=record,
        )
        return [launch] if record else []

    def geometry(self) -> AnimatGeometry:
        """The static description used by the USD export and the figures."""
        scene = self.scene
        index = {b.name: i for i, b in enumerate(scene.bodies)}
        bodies = tuple(
            BodyGeometry(
                b.name, np.asarray(m.mesh.vertices, dtype=np.float64), np.asarray(m.mesh.faces, dtype=np.int64)
            )
            for b, m in zip(scene.bodies, self._bodies)
        )
        muscles = tuple(
            MuscleGeometry(m.name, m.kind, tuple((index[a.body], tuple(a.point)) for a in m.path), m.command)
            for m in scene.muscles
        )
        eyes = tuple(
            EyeGeometry(
                s.name, index[s.body], tuple(s.point), tuple(np.asarray(s.direction) / np.linalg.norm(s.direction))
            )
            for s in scene.sensors
        )
        start = self.rest_tracked_point()
        tip_body, tip_point = scene_tip(scene)
        limits = np.radians(np.array([j.limits_deg for j in scene.joints], dtype=np.float64).reshape(-1, 2))
        return AnimatGeometry(
            scene=scene.name,
            bodies=bodies,
            hinge_names=tuple(j.name for j in scene.joints),
            muscles=muscles,
            eyes=eyes,
            light=tuple(scene.light),
            start=tuple(start),
            surface_height=scene.water.surface_height,
            hinge_limits=limits,
            command_names=tuple(scene.controller.outputs),
            tip_body=tip_body,
            tip_point=tip_point,
        )

    def rest_tracked_point(self) -> np.ndarray:
        """World position of the tracked point (see ``[fitness] point``) in the rest pose, m."""
        model = self.world.model
        com = np.array([b.position for b in self.scene.bodies]) + quat_rotate(
            np.array([b.quaternion for b in self.scene.bodies]), model.copy_body_com
        )
        if self.scene.fitness_point == "com":
            mass = model.copy_body_mass
            return (mass[:, None] * com).sum(0) / mass.sum()
        return com[self.scene.body_index(self.scene.fitness_point)]
