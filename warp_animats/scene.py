"""Scenes: animats as TOML files, loaded into frozen, validated dataclasses.

A scene file declares everything an experiment needs, so that a new animat is a new file and no code:

* ``[scene]`` name and description; ``[simulation]`` time step, substeps, episode length, mesh resolution;
* ``[water]`` (see :class:`warp_animats.water.Water`), ``[light]`` position, ``[fitness]`` tracked point;
* ``[[bodies]]`` (box or ellipsoid, size, density, pose), ``[[joints]]`` (hinges), ``[[muscles]]``, ``[[drives]]``,
  ``[[sensors]]`` (eyes);
* ``[controller]`` (network inputs, hidden units, outputs) and ``[evolution]`` (the paper's ESP settings).

Units are SI (m, kg, s, N); angles in files are in degrees (``*_deg`` keys). Poses are the rest pose in world
coordinates, z up. Every problem in a file is reported as ``<file>: <entry>: <field>: <what is wrong>``.

Network inputs are named in ``controller.inputs``: ``"<eye>.angle"`` (signed angle to the light, scaled by 1/pi into
[-1, 1]), ``"<eye>.intensity"`` (light intensity ``1 / (1 + (d / d_ref)^2)`` in (0, 1]) and ``"<joint>"`` (hinge
angle, mapped from its limits onto [-1, 1]).
"""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .muscles import MUSCLE_KINDS
from .transforms import quat_multiply
from .water import Water

# The installed package ``warp_animats.scenes`` (``scenes/`` in the source tree, ``warp_animats/scenes`` in a wheel).
SCENE_DIR = Path(importlib.import_module("warp_animats.scenes").__file__).resolve().parent


class SceneError(ValueError):
    """A scene file that cannot be used; the message names the file, the entry and the field."""


# ----------------------------------------------------------------------------------------------------------------------
# dataclasses


@dataclass(frozen=True)
class SimulationSpec:
    """Time stepping of an episode.

    Attributes:
        dt: Physics time step, s.
        substeps: Physics steps per control step (the control period is ``dt * substeps``).
        episode_seconds: Episode length, s.
        mesh_segments: Box resolution: triangle pieces along a box's longest side.
        ellipsoid_subdivisions: Icosphere level of ellipsoids (0: 20 faces, each level x4).
        joint_iterations: Gauss-Seidel passes over the hinges per physics step.
    """

    dt: float
    substeps: int
    episode_seconds: float
    mesh_segments: int = 2
    ellipsoid_subdivisions: int = 1
    joint_iterations: int = 2

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self.dt * self.substeps

    @property
    def control_steps(self) -> int:
        """Control steps per episode."""
        return max(1, round(self.episode_seconds / self.control_dt))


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
    """A muscle attachment: a point (body frame, m) on a named body."""

    body: str
    point: tuple


@dataclass(frozen=True)
class MuscleSpec:
    """A muscle; see :class:`warp_animats.muscles.MuscleDef` for the meaning and units of each field."""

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


# ----------------------------------------------------------------------------------------------------------------------
# loading


class _Reader:
    """Typed access to one table of a scene file, with errors that name the file, the entry and the field."""

    def __init__(self, file: str, entry: str, table):
        self.file, self.entry = file, entry
        if not isinstance(table, dict):
            self.fail(None, f"must be a table, got {type(table).__name__}")
        self.table = table
        self.used: set[str] = set()

    def fail(self, key, message):
        where = f"{self.file}: {self.entry}" + (f": field '{key}'" if key else "")
        raise SceneError(f"{where}: {message}")

    def _get(self, key, default, required):
        self.used.add(key)
        if key not in self.table:
            if required:
                self.fail(key, "is missing")
            return default, False
        return self.table[key], True

    def str(self, key, default=None, *, required=True, choices=None):
        value, given = self._get(key, default, required)
        if given:
            if not isinstance(value, str) or not value:
                self.fail(key, f"must be a non-empty string, got {value!r}")
            if choices is not None and value not in choices:
                self.fail(key, f"must be one of {sorted(choices)}, got {value!r}")
        return value

    def num(self, key, default=None, *, required=True, positive=False, nonneg=False, minimum=None, maximum=None):
        value, given = self._get(key, default, required)
        if not given:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value!r}")
        if positive and value <= 0.0:
            self.fail(key, f"must be positive, got {value!r}")
        if nonneg and value < 0.0:
            self.fail(key, f"must be non-negative, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be <= {maximum}, got {value!r}")
        return value

    def int(self, key, default=None, *, required=True, minimum=None):
        value, given = self._get(key, default, required)
        if not given:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value!r}")
        return value

    def vec(self, key, default=None, *, n=3, required=True, positive=False, nonzero=False):
        value, given = self._get(key, default, required)
        if not given:
            return value
        ok = isinstance(value, list) and len(value) == n
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        if not ok:
            self.fail(key, f"must be a list of {n} finite numbers, got {value!r}")
        if positive and any(v <= 0 for v in value):
            self.fail(key, f"must be {n} positive numbers, got {value!r}")
        if nonzero and all(v == 0 for v in value):
            self.fail(key, "must not be the zero vector")
        return tuple(float(v) for v in value)

    def strings(self, key, *, required=True):
        value, given = self._get(key, None, required)
        if given and (not isinstance(value, list) or not all(isinstance(v, str) and v for v in value) or not value):
            self.fail(key, f"must be a non-empty list of strings, got {value!r}")
        return tuple(value) if given else ()

    def done(self):
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            self.fail(unknown[0], f"is not a known field here (known: {', '.join(sorted(self.used))})")


def _entries(file, data, key, *, required=True):
    value = data.get(key, None)
    if value is None:
        if required:
            raise SceneError(f"{file}: [[{key}]]: is missing (at least one entry is needed)")
        return []
    if not isinstance(value, list):
        raise SceneError(f"{file}: [[{key}]]: must be an array of tables")
    return value


def scene_path(name_or_path: str | Path) -> Path:
    """Resolves a scene name from ``scenes/`` (e.g. ``"plate_fish"``) or a path to a ``.toml`` file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SceneError(f"{p}: scene file does not exist")
        return p
    candidate = SCENE_DIR / f"{name_or_path}.toml"
    if not candidate.is_file():
        known = ", ".join(available_scenes())
        raise SceneError(f"unknown scene '{name_or_path}': give a name from scenes/ ({known}) or a path to a .toml")
    return candidate


def available_scenes() -> list[str]:
    """Names of the scenes shipped in ``scenes/``."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))


def load_scene(name_or_path: str | Path) -> Scene:
    """Loads and validates a scene by name or path; raises :class:`SceneError` naming file, entry and field."""
    path = scene_path(name_or_path)
    file = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{file}: not valid TOML: {e}") from None
    return parse_scene(data, file=file)


_TOP_KEYS = {
    "scene",
    "simulation",
    "water",
    "light",
    "fitness",
    "bodies",
    "joints",
    "muscles",
    "drives",
    "sensors",
    "controller",
    "evolution",
}


def parse_scene(data: dict, *, file: str = "<scene>") -> Scene:
    """Validates a parsed scene table (the content of a TOML file)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise SceneError(f"{file}: top level: field '{unknown[0]}' is not a known table (known: {sorted(_TOP_KEYS)})")

    def table(key, required=True):
        if key not in data:
            if required:
                raise SceneError(f"{file}: [{key}]: is missing")
            return _Reader(file, f"[{key}]", {})
        return _Reader(file, f"[{key}]", data[key])

    r = table("scene")
    name = r.str("name")
    description = r.str("description", "", required=False)
    r.done()

    r = table("simulation")
    sim = SimulationSpec(
        dt=r.num("dt", positive=True),
        substeps=r.int("substeps", minimum=1),
        episode_seconds=r.num("episode_seconds", positive=True),
        mesh_segments=r.int("mesh_segments", 2, required=False, minimum=1),
        ellipsoid_subdivisions=r.int("ellipsoid_subdivisions", 1, required=False, minimum=0),
        joint_iterations=r.int("joint_iterations", 2, required=False, minimum=1),
    )
    r.done()

    r = table("water", required=False)
    surface = r.num("surface_height", None, required=False)
    water_kwargs = dict(
        density=r.num("density", 1000.0, required=False, positive=True),
        drag_coefficient=r.num("drag_coefficient", 1.0, required=False, positive=True),
        linear_drag=r.num("linear_drag", 0.0, required=False, nonneg=True),
        skin_friction=r.num("skin_friction", 0.0, required=False, nonneg=True),
        current=r.vec("current", (0.0, 0.0, 0.0), required=False),
        surface_height=surface,
    )
    r.done()
    water = Water(**water_kwargs)

    r = table("light")
    light = r.vec("position")
    r.done()

    bodies, body_names = [], {}
    for i, entry in enumerate(_entries(file, data, "bodies")):
        r = _Reader(file, f"[[bodies]] entry {i + 1}", entry)
        bname = r.str("name")
        r.entry = f"[[bodies]] '{bname}'"
        if bname in body_names:
            r.fail("name", "is used by another body")
        body = BodySpec(
            name=bname,
            shape=r.str("shape", choices={"box", "ellipsoid"}),
            size=r.vec("size", positive=True),
            density=r.num("density", positive=True),
            position=r.vec("position"),
            euler_deg=r.vec("euler_deg", (0.0, 0.0, 0.0), required=False),
        )
        r.done()
        body_names[bname] = i
        bodies.append(body)

    def body_ref(r, key):
        value = r.str(key)
        if value not in body_names:
            r.fail(key, f"refers to body '{value}', which does not exist (bodies: {', '.join(body_names)})")
        return value

    joints, joint_names, children = [], {}, {}
    for i, entry in enumerate(_entries(file, data, "joints", required=False)):
        r = _Reader(file, f"[[joints]] entry {i + 1}", entry)
        jname = r.str("name")
        r.entry = f"[[joints]] '{jname}'"
        if jname in joint_names:
            r.fail("name", "is used by another joint")
        parent, child = body_ref(r, "parent"), body_ref(r, "child")
        if parent == child:
            r.fail("child", "must differ from parent")
        if body_names[child] == 0:
            r.fail("child", f"'{child}' is the root body (the first body), which cannot be a joint's child")
        if child in children:
            r.fail("child", f"'{child}' is already the child of joint '{children[child]}'")
        children[child] = jname
        limits = r.vec("limits_deg", n=2)
        if limits[0] > limits[1]:
            r.fail("limits_deg", f"lower limit {limits[0]} is above upper limit {limits[1]}")
        if limits[0] < -180.0 or limits[1] > 180.0:
            r.fail("limits_deg", f"limits must lie in [-180, 180] degrees, got {list(limits)}")
        joint = JointSpec(
            name=jname,
            parent=parent,
            child=child,
            anchor=r.vec("anchor"),
            axis=r.vec("axis", nonzero=True),
            limits_deg=limits,
            stiffness=r.num("stiffness", 0.0, required=False, nonneg=True),
            damping=r.num("damping", 0.0, required=False, nonneg=True),
            limit_stiffness=r.num("limit_stiffness", 0.0, required=False, nonneg=True),
            limit_damping=r.num("limit_damping", 0.0, required=False, nonneg=True),
        )
        r.done()
        joint_names[jname] = i
        joints.append(joint)
    _check_tree(file, bodies, joints)

    r = table("controller")
    inputs = r.strings("inputs")
    hidden = r.int("hidden", minimum=1)
    outputs = r.strings("outputs")
    r.done()
    n_out = len(outputs)

    muscles, muscle_names = [], set()
    for i, entry in enumerate(_entries(file, data, "muscles", required=False)):
        r = _Reader(file, f"[[muscles]] entry {i + 1}", entry)
        mname = r.str("name")
        r.entry = f"[[muscles]] '{mname}'"
        if mname in muscle_names:
            r.fail("name", "is used by another muscle")
        muscle_names.add(mname)
        kind = r.str("kind", choices=set(MUSCLE_KINDS))
        raw_path, _ = r._get("path", None, True)
        if not isinstance(raw_path, list) or len(raw_path) < 2:
            r.fail("path", "must list at least two attachments ({ body = ..., point = [x, y, z] })")
        path = []
        for k, att in enumerate(raw_path):
            ar = _Reader(file, f"{r.entry}: path[{k}]", att)
            path.append(AttachmentSpec(body=body_ref(ar, "body"), point=ar.vec("point")))
            ar.done()
        command = r.int("command", minimum=0)
        if command >= n_out:
            r.fail("command", f"{command} is not an output index (controller has {n_out} outputs: 0..{n_out - 1})")
        spec = MuscleSpec(
            name=mname,
            kind=kind,
            path=tuple(path),
            command=command,
            stiffness=r.num("stiffness", nonneg=True),
            damping=r.num("damping", nonneg=True),
            rest_length=r.num("rest_length", None, required=False, positive=True),
            sigma=r.num("sigma", 0.0, required=kind == "spring", minimum=0.0, maximum=0.999999),
            side=r.int("side", 1, required=kind == "spring"),
            max_force=r.num("max_force", 0.0, required=kind == "viscoelastic", nonneg=True),
            rest_length_scale=r.num("rest_length_scale", 1.0, required=False, positive=True),
            tension_limit=r.num("tension_limit", None, required=False, minimum=1.0),
        )
        if kind != "viscoelastic" and spec.tension_limit is not None:
            r.fail("tension_limit", "applies to viscoelastic muscles only: remove it")
        if spec.side not in (1, -1):
            r.fail("side", f"must be 1 (active) or -1 (passive), got {spec.side}")
        r.done()
        muscles.append(spec)

    drives, driven = [], set()
    for i, entry in enumerate(_entries(file, data, "drives", required=False)):
        r = _Reader(file, f"[[drives]] entry {i + 1}", entry)
        jname = r.str("joint")
        if jname not in joint_names:
            r.fail("joint", f"refers to joint '{jname}', which does not exist")
        if jname in driven:
            r.fail("joint", f"'{jname}' is driven twice")
        if joints[joint_names[jname]].stiffness <= 0.0:
            r.fail("joint", f"joint '{jname}' needs a positive stiffness to be driven")
        driven.add(jname)
        command = r.int("command", minimum=0)
        if command >= n_out:
            r.fail("command", f"{command} is not an output index (controller has {n_out} outputs: 0..{n_out - 1})")
        model = r.str("model", "compliant", required=False, choices=DRIVE_MODELS)
        r.done()
        drives.append(DriveSpec(joint=jname, command=command, model=model))

    sensors, sensor_names = [], set()
    for i, entry in enumerate(_entries(file, data, "sensors", required=False)):
        r = _Reader(file, f"[[sensors]] entry {i + 1}", entry)
        sname = r.str("name")
        r.entry = f"[[sensors]] '{sname}'"
        if sname in sensor_names:
            r.fail("name", "is used by another sensor")
        sensor_names.add(sname)
        sensors.append(
            SensorSpec(
                name=sname,
                body=body_ref(r, "body"),
                point=r.vec("point"),
                direction=r.vec("direction", nonzero=True),
                intensity_distance=r.num("intensity_distance", 0.5, required=False, positive=True),
            )
        )
        r.done()

    r = _Reader(file, "[controller]", data["controller"])
    for k, name_in in enumerate(inputs):
        base, _, what = name_in.partition(".")
        if what:
            if base not in sensor_names or what not in ("angle", "intensity"):
                r.fail(
                    "inputs",
                    f"input {k} '{name_in}': expected '<sensor>.angle' or '<sensor>.intensity' "
                    f"with a sensor in {sorted(sensor_names)}",
                )
        elif name_in not in joint_names:
            r.fail("inputs", f"input {k} '{name_in}' is neither a joint nor '<sensor>.angle|intensity'")
    used = {m.command for m in muscles} | {d.command for d in drives}
    unused = sorted(set(range(n_out)) - used)
    if unused:
        r.fail("outputs", f"output {unused[0]} ('{outputs[unused[0]]}') drives no muscle or joint")

    r = table("fitness", required=False)
    point = r.str("point", "com", required=False)
    if point != "com" and point not in body_names:
        r.fail("point", f"must be 'com' (the animat's centre of mass) or a body name, got '{point}'")
    r.done()

    r = table("evolution", required=False)
    evo = EvolutionSpec(
        subpop_size=r.int("subpop_size", 10, required=False, minimum=1),
        trials=r.int("trials", 10, required=False, minimum=1),
        stagnation=r.int("stagnation", 10, required=False, minimum=1),
        generations=r.int("generations", 50, required=False, minimum=1),
    )
    r.done()

    return Scene(
        name=name,
        description=description,
        path=file,
        simulation=sim,
        water=water,
        light=light,
        fitness_point=point,
        bodies=tuple(bodies),
        joints=tuple(joints),
        muscles=tuple(muscles),
        drives=tuple(drives),
        sensors=tuple(sensors),
        controller=ControllerSpec(inputs=inputs, hidden=hidden, outputs=outputs),
        evolution=evo,
    )


def _check_tree(file, bodies, joints):
    """Every body but the first must hang on the first through joints (one articulation per animat)."""
    parent = {j.child: j.parent for j in joints}
    root = bodies[0].name
    for b in bodies[1:]:
        seen, x = {b.name}, b.name
        while x != root:
            if x not in parent:
                raise SceneError(f"{file}: [[bodies]] '{b.name}': is not connected to the root body '{root}' by joints")
            x = parent[x]
            if x in seen:
                raise SceneError(f"{file}: [[joints]]: joints form a loop through body '{x}'")
            seen.add(x)
