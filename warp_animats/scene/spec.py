"""Scenes as pure data: frozen dataclasses that describe an animat, its water and its experiment.

Nothing here imports the simulator; :mod:`warp_animats.scene.parse` fills these from a TOML file and validates every
field once, and the simulator builds from them. Each field's default is defined here only (the parser reads it from
the dataclass). Units are SI (m, kg, s, N); angles in ``*_deg`` fields are in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ..transforms import quat_multiply

__all__ = [
    "DRAG_INTEGRATIONS",
    "DRAG_RULES",
    "DRIVE_MODELS",
    "IMPACT_MODES",
    "JOINT_SOLVERS",
    "MAX_ELLIPSOID_SUBDIVISIONS",
    "MAX_MESH_SEGMENTS",
    "MAX_TRIANGLES_PER_ANIMAT",
    "MAX_TRIANGLES_PER_MODEL",
    "MUSCLE_KINDS",
    "AnalysisSpec",
    "AttachmentSpec",
    "BodySpec",
    "ControllerSpec",
    "DriveSpec",
    "EvolutionSpec",
    "JointSpec",
    "MuscleSpec",
    "Scene",
    "SensorSpec",
    "SimulationSpec",
    "Water",
    "animat_triangle_count",
    "default_of",
    "triangle_count",
]

#: Drag rules of :class:`Water` (``[water] drag_rule``): the paper's eq. 3 at each triangle's centroid, or the same
#: law integrated exactly over each triangle (docs/design/water.md).
DRAG_RULES = ("centroid", "exact")
#: Time integration of the drag (``[water] drag_integration``): explicit (the wrench at the step's velocity), or
#: linearly implicit with the drag's exact Jacobian (docs/design/water.md, "Implicit drag").
DRAG_INTEGRATIONS = ("explicit", "implicit")
#: Hinge projections (``[simulation] joint_solver``): Gauss-Seidel passes over the hinges (``joint_iterations`` of
#: them), or all of an animat's hinges solved jointly each step (docs/design/throughput.md, "A direct hinge solve").
JOINT_SOLVERS = ("gauss_seidel", "direct")
#: How a hard limit's impact is resolved (``[simulation] impacts``): at the end of the step it falls in (first
#: order), or ``"refined"``: a copy's step that brings a hinge onto a hard limit is taken again in substeps (first
#: order in the substep; docs/design/physics.md, "Impacts in refined steps").
IMPACT_MODES = ("step", "refined")
#: Muscle models (``[[muscles]] kind``) and their kernel codes.
MUSCLE_KINDS = {"spring": 0, "viscoelastic": 1}
#: Largest ``[simulation] mesh_segments``: a 256-segment plate already has ~2e5 triangles.
MAX_MESH_SEGMENTS = 256
#: Largest ``[simulation] ellipsoid_subdivisions`` (20 * 4^6 = 81,920 triangles an ellipsoid).
MAX_ELLIPSOID_SUBDIVISIONS = 6
#: Largest number of water triangles of one animat (each costs ~70 bytes a copy on the device).
MAX_TRIANGLES_PER_ANIMAT = 1_000_000
#: Largest number of water triangles of a whole batched model (all copies: ~7 GB of device memory).
MAX_TRIANGLES_PER_MODEL = 100_000_000


def default_of(cls, name: str):
    """The default of dataclass ``cls``'s field ``name`` (the one source of every scene default)."""
    for f in fields(cls):
        if f.name == name:
            return f.default
    raise KeyError(f"{cls.__name__} has no field {name!r}")


@dataclass(frozen=True)
class SimulationSpec:
    """Time stepping of an episode.

    Attributes:
        dt: Physics time step, s.
        substeps: Physics steps per control step (the control period is ``dt * substeps``).
        episode_seconds: Episode length, s.
        mesh_segments: Box resolution: triangle pieces along a box's longest side.
        ellipsoid_subdivisions: Icosphere level of ellipsoids (0: 20 faces, each level x4).
        joint_iterations: Gauss-Seidel passes over the hinges per physics step (``joint_solver = "gauss_seidel"``).
        joint_solver: The hinge projection, one of :data:`JOINT_SOLVERS`: ``"gauss_seidel"`` (default) or
            ``"direct"`` (every hinge of the animat solved jointly; ``joint_iterations`` then unused).
        impacts: How a hard limit's impact is resolved, one of :data:`IMPACT_MODES`: ``"step"`` (default) or
            ``"refined"``.
        impact_substeps: Substeps of a step split at an impact (``impacts = "refined"``).
    """

    dt: float
    substeps: int
    episode_seconds: float
    mesh_segments: int = 2
    ellipsoid_subdivisions: int = 1
    joint_iterations: int = 2
    joint_solver: str = "gauss_seidel"
    impacts: str = "step"
    impact_substeps: int = 8

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self.dt * self.substeps

    @property
    def control_steps(self) -> int:
        """Control steps per episode."""
        return max(1, round(self.episode_seconds / self.control_dt))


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
        drag_rule: How drag is evaluated per triangle: ``"centroid"`` (the paper's eq. 3 at the triangle's centroid,
            on its wet area fraction) or ``"exact"`` (the same law integrated exactly over the triangle's wet,
            leading part: the limit of infinitely fine sub-surfaces; see docs/design/water.md).
        added_mass: The water's added mass, as a multiple of each body's ideal-fluid tensors (from its shape and
            ``density``; ``warp_animats.added_mass``), dimensionless >= 0: 0 (default, the paper's model) off, 1 the
            ideal fluid's; integrated implicitly in each body's effective mass (docs/design/added_mass.md).
        drag_integration: ``"explicit"`` (default: the drag wrench at the step's velocity) or ``"implicit"`` (the
            pressure drag linearly implicit, ``(M - dt dF/dv)`` in each body's velocity step: stable however stiff
            the drag of a light body; skin friction stays explicit; docs/design/water.md, "Implicit drag").
    """

    density: float = 1000.0
    drag_coefficient: float = 1.0
    linear_drag: float = 0.0
    skin_friction: float = 0.0
    current: tuple = (0.0, 0.0, 0.0)
    surface_height: float | None = None
    gravity: float = 9.81
    buoyancy: bool = True
    drag_rule: str = "centroid"
    added_mass: float = 0.0
    drag_integration: str = "explicit"

    def __post_init__(self):
        if not isinstance(self.drag_rule, str) or self.drag_rule not in DRAG_RULES:
            allowed = ", ".join(repr(r) for r in DRAG_RULES)
            raise ValueError(f"Water.drag_rule must be one of {allowed}, got {self.drag_rule!r}")
        if not isinstance(self.drag_integration, str) or self.drag_integration not in DRAG_INTEGRATIONS:
            allowed = ", ".join(repr(r) for r in DRAG_INTEGRATIONS)
            raise ValueError(f"Water.drag_integration must be one of {allowed}, got {self.drag_integration!r}")
        for name in ("density", "drag_coefficient", "gravity"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"Water.{name} must be a positive finite number, got {value!r}")
        for name in ("linear_drag", "skin_friction", "added_mass"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"Water.{name} must be a non-negative finite number, got {value!r}")
        cur = np.asarray(self.current, dtype=np.float64)
        if cur.shape != (3,) or not np.all(np.isfinite(cur)):
            raise ValueError(f"Water.current must be 3 finite numbers (m/s), got {self.current!r}")
        if self.surface_height is not None and not math.isfinite(self.surface_height):
            raise ValueError(f"Water.surface_height must be finite or None, got {self.surface_height!r}")


@dataclass(frozen=True)
class BodySpec:
    """A rigid body.

    Attributes:
        name: Unique name.
        shape: ``"box"`` (full extents ``size``) or ``"ellipsoid"`` (semi-axes ``size``).
        size: Three positive lengths, m.
        density: kg/m^3.
        position: Rest position of the body origin (its centre), m.
        euler_deg: Rest orientation, extrinsic x-y-z rotations, degrees.
    """

    name: str
    shape: str
    size: tuple
    density: float
    position: tuple
    euler_deg: tuple = (0.0, 0.0, 0.0)

    @property
    def quaternion(self) -> tuple:
        """Rest orientation as (x, y, z, w)."""
        q = np.array([0.0, 0.0, 0.0, 1.0])
        for axis, deg in enumerate(self.euler_deg):  # extrinsic: q = qz * qy * qx
            half = math.radians(deg) / 2.0
            r = np.zeros(4)
            r[axis] = math.sin(half)
            r[3] = math.cos(half)
            q = quat_multiply(r, q)
        return tuple(q)


@dataclass(frozen=True)
class JointSpec:
    """A hinge between two bodies.

    Attributes:
        name: Unique name.
        parent: Parent body name.
        child: Child body name.
        anchor: Rest position of the hinge, m.
        axis: Hinge axis at rest (world), normalised when built.
        limits_deg: (lower, upper) angle limits, degrees.
        stiffness: Torsional stiffness toward 0 (passive) or toward the drive target, N m/rad (0: free).
        damping: Damping of the hinge's rotation, N m s/rad (``-damping dtheta/dt``; with a drive, a PD servo).
        limit_stiffness: Stiffness of soft end stops at the limits, N m/rad (0: hard limits).
        limit_damping: Damping of the soft end stops, N m s/rad.
    """

    name: str
    parent: str
    child: str
    anchor: tuple
    axis: tuple
    limits_deg: tuple
    stiffness: float = 0.0
    damping: float = 0.0
    limit_stiffness: float = 0.0
    limit_damping: float = 0.0


@dataclass(frozen=True)
class AttachmentSpec:
    """A muscle attachment: a point fixed on a body.

    Attributes:
        body: The body: its name in a scene, its index within one animat once built (``muscles.Attachment``).
        point: Position in the body's frame, m.
    """

    body: str | int
    point: tuple


@dataclass(frozen=True)
class MuscleSpec:
    """One muscle: a path of attachment points from origin over optional via points to insertion (the scene's
    muscle; the simulator takes the same class with body indices in ``path``: ``muscles.MuscleDef``).

    Attributes:
        name: Unique name.
        kind: ``"spring"`` (elastic-spring model, eqs 4-7) or ``"viscoelastic"`` (eqs 8-10).
        path: Attachments, origin first and insertion last (at least two).
        command: Index of the command (network output) that drives it.
        stiffness: ``k``: N/m (spring) or 1/m (viscoelastic), >= 0.
        damping: ``b``: N s/m (spring) or s/m (viscoelastic), >= 0.
        rest_length: Natural length at ``z = 0``, m (``L(0)`` of eqs 6-7, ``L_v`` of eq. 9); None: the path length in
            the rest pose.
        sigma: Spring only: maximal relative change of the natural length, in [0, 1).
        side: Spring only: +1 for the active, -1 for the passive muscle of a pair.
        max_force: Viscoelastic only: ``U``, the maximal contracting force, N, >= 0.
        rest_length_scale: Multiplies the natural length (``rest_length``, or the rest pose's path length), > 0;
            evolved muscles (:mod:`warp_animats.muscle_genes`) change it.
        tension_limit: Viscoelastic only: the largest tension as a multiple of the contracting force ``u``, >= 1
            (a Hill muscle's lengthening force saturates near 1.5-1.8 times its isometric force); None: eq. 8 as
            written, whose stiffness and damping terms add force without bound to a muscle stretched beyond its
            natural length or lengthening fast.
    """

    name: str
    kind: str
    path: tuple
    command: int
    stiffness: float
    damping: float
    rest_length: float | None = None
    sigma: float = 0.0
    side: int = 1
    max_force: float = 0.0
    rest_length_scale: float = 1.0
    tension_limit: float | None = None


#: How a drive's stiffness pulls toward its target (``[[drives]] model``).
DRIVE_MODELS = ("compliant", "explicit")


@dataclass(frozen=True)
class DriveSpec:
    """A directly driven hinge: ``joint`` follows the target set by ``command`` (spanning its limits).

    Attributes:
        joint: The driven joint; its ``stiffness`` (and ``damping``) make the drive.
        command: Network output that sets the target.
        model: How the stiffness pulls toward the target. ``"explicit"``: a torque ``stiffness (target - theta)``
            at the start of the step, like every other force (second order; the step must satisfy the explicit
            bound, which building the model checks). ``"compliant"`` (the default, and the only model before
            ``explicit`` existed, so older scene files keep their meaning): a compliant constraint in the hinge
            solver, stable at any stiffness but first order, with a numerical damping that shrinks with the step.
    """

    joint: str
    command: int
    model: str = "compliant"


@dataclass(frozen=True)
class SensorSpec:
    """A photo sensor (eye).

    Attributes:
        name: Unique name.
        body: Body it sits on.
        point: Position in the body frame, m.
        direction: Viewing direction in the body frame (normalised when built).
        intensity_distance: ``d_ref`` of the intensity reading ``1 / (1 + (d / d_ref)^2)``, m.
    """

    name: str
    body: str
    point: tuple
    direction: tuple
    intensity_distance: float = 0.5


@dataclass(frozen=True)
class ControllerSpec:
    """The recurrent network's shape.

    Attributes:
        inputs: Named inputs (see the module docstring), one per input unit.
        hidden: Hidden units.
        outputs: Names of the outputs (commands), one per output unit.
    """

    inputs: tuple
    hidden: int
    outputs: tuple


@dataclass(frozen=True)
class EvolutionSpec:
    """The paper's ESP settings for this animat (scene defaults of ``run_esp.py``)."""

    subpop_size: int = 10
    trials: int = 10
    stagnation: int = 10
    generations: int = 50


@dataclass(frozen=True)
class AnalysisSpec:
    """What the experiments measure on this animat (``[analysis]``; empty for animats that need none).

    Attributes:
        range_joints: Joints whose swept range the reproduction reports (the paper's Fig. 16: one leg's joints).
        fold_muscles: Muscles an open-loop stroke contracts to fold the legs.
        kick_muscles: Muscles an open-loop stroke contracts to kick.
        toe_muscle: Muscle an open-loop stroke may add to the kick (None: none).
        mirror_suffix: Suffix of the muscle names above (``<name><suffix>``); the other side shares their outputs.
        tip_body: Body whose tip's sideways excursion gives the tail-beat (or stroke) frequency, amplitude and
            Strouhal number (:func:`warp_animats.analysis.swim_kinematics`); None: the body whose rest-pose centre
            is farthest from the first body's (the first such body listed).
        tip_point: The tip in ``tip_body``'s frame, m (needs ``tip_body``; inside the body's bounding box); None: the
            end of the body's longest axis farther from the first body's centre in the rest pose.
    """

    range_joints: tuple = ()
    fold_muscles: tuple = ()
    kick_muscles: tuple = ()
    toe_muscle: str | None = None
    mirror_suffix: str = ""
    tip_body: str | None = None
    tip_point: tuple | None = None


@dataclass(frozen=True)
class Scene:
    """A loaded, validated scene."""

    name: str
    description: str
    path: str
    simulation: SimulationSpec
    water: Water
    light: tuple
    fitness_point: str
    bodies: tuple
    joints: tuple
    muscles: tuple
    drives: tuple
    sensors: tuple
    controller: ControllerSpec
    evolution: EvolutionSpec = field(default_factory=EvolutionSpec)
    analysis: AnalysisSpec = field(default_factory=AnalysisSpec)

    def body_index(self, name: str) -> int:
        """Index of a body by name."""
        return [b.name for b in self.bodies].index(name)

    def joint_index(self, name: str) -> int:
        """Index of a joint by name."""
        return [j.name for j in self.joints].index(name)

    @property
    def n_inputs(self) -> int:
        """Network inputs."""
        return len(self.controller.inputs)

    @property
    def n_outputs(self) -> int:
        """Network outputs (commands)."""
        return len(self.controller.outputs)


def triangle_count(body: BodySpec, sim: SimulationSpec) -> int:
    """Water triangles of a body's mesh at the scene's resolution (as ``warp_animats.mesh`` builds it)."""
    if body.shape == "ellipsoid":
        return 20 * 4**sim.ellipsoid_subdivisions
    longest = max(body.size)
    n = [max(1, math.ceil(sim.mesh_segments * e / longest - 1e-9)) for e in body.size]
    return 4 * (n[0] * n[1] + n[1] * n[2] + n[2] * n[0])


def animat_triangle_count(scene: Scene) -> int:
    """Water triangles of one copy of the scene's animat."""
    return sum(triangle_count(b, scene.simulation) for b in scene.bodies)
