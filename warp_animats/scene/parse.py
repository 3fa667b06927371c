"""Reading scene files: TOML into the validated, frozen dataclasses of :mod:`warp_animats.scene.spec`.

Every field is checked once, here, and every problem is one :class:`SceneError` that names the file, the entry and
the field (``<file>: <entry>: field '<key>': <what is wrong>``): a file that is not UTF-8 text or not TOML, an
unknown field, a value of the wrong type or out of range, a reference to something that does not exist, and sizes
beyond what can be built (mesh resolution, triangles per animat), with the limit.
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .spec import (
    DRAG_INTEGRATIONS,
    DRAG_RULES,
    DRIVE_MODELS,
    IMPACT_MODES,
    JOINT_SOLVERS,
    MAX_ELLIPSOID_SUBDIVISIONS,
    MAX_MESH_SEGMENTS,
    MAX_TRIANGLES_PER_ANIMAT,
    MAX_TRIANGLES_PER_MODEL,
    MUSCLE_KINDS,
    AnalysisSpec,
    AttachmentSpec,
    BodySpec,
    ControllerSpec,
    DriveSpec,
    EvolutionSpec,
    JointSpec,
    MuscleSpec,
    Scene,
    SensorSpec,
    SimulationSpec,
    Water,
    animat_triangle_count,
    default_of,
    triangle_count,
)

__all__ = [
    "SCENE_DIR",
    "SceneError",
    "available_scenes",
    "check_model_size",
    "load_scene",
    "parse_scene",
    "scene_path",
]

# The installed package ``warp_animats.scenes`` (``scenes/`` in the source tree, ``warp_animats/scenes`` in a wheel).
SCENE_DIR = Path(importlib.import_module("warp_animats.scenes").__file__).resolve().parent


class SceneError(ValueError):
    """A scene file that cannot be used; the message names the file, the entry and the field."""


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

    def int(self, key, default=None, *, required=True, minimum=None, maximum=None):
        value, given = self._get(key, default, required)
        if not given:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be <= {maximum} (larger meshes cannot be built), got {value!r}")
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
        raw = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{file}: cannot be read ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError(
            f"{file}: is not a text file (a scene is UTF-8 TOML; byte {e.start} is not UTF-8): give a .toml scene"
        ) from None
    try:
        data = tomllib.loads(text)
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
    "analysis",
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

    def sim_default(key):
        return default_of(SimulationSpec, key)

    sim = SimulationSpec(
        dt=r.num("dt", positive=True),
        substeps=r.int("substeps", minimum=1),
        episode_seconds=r.num("episode_seconds", positive=True),
        mesh_segments=r.int(
            "mesh_segments", sim_default("mesh_segments"), required=False, minimum=1, maximum=MAX_MESH_SEGMENTS
        ),
        ellipsoid_subdivisions=r.int(
            "ellipsoid_subdivisions",
            sim_default("ellipsoid_subdivisions"),
            required=False,
            minimum=0,
            maximum=MAX_ELLIPSOID_SUBDIVISIONS,
        ),
        joint_iterations=r.int("joint_iterations", sim_default("joint_iterations"), required=False, minimum=1),
        joint_solver=r.str("joint_solver", sim_default("joint_solver"), required=False, choices=JOINT_SOLVERS),
        impacts=r.str("impacts", sim_default("impacts"), required=False, choices=IMPACT_MODES),
        impact_substeps=r.int("impact_substeps", sim_default("impact_substeps"), required=False, minimum=1),
    )
    r.done()

    r = table("water", required=False)

    def water_default(key):
        return default_of(Water, key)

    water_kwargs = dict(
        density=r.num("density", water_default("density"), required=False, positive=True),
        drag_coefficient=r.num("drag_coefficient", water_default("drag_coefficient"), required=False, positive=True),
        linear_drag=r.num("linear_drag", water_default("linear_drag"), required=False, nonneg=True),
        skin_friction=r.num("skin_friction", water_default("skin_friction"), required=False, nonneg=True),
        current=r.vec("current", water_default("current"), required=False),
        surface_height=r.num("surface_height", water_default("surface_height"), required=False),
        drag_rule=r.str("drag_rule", water_default("drag_rule"), required=False, choices=DRAG_RULES),
        added_mass=r.num("added_mass", default_of(Water, "added_mass"), required=False, nonneg=True),
        drag_integration=r.str(
            "drag_integration", water_default("drag_integration"), required=False, choices=DRAG_INTEGRATIONS
        ),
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
            euler_deg=r.vec("euler_deg", default_of(BodySpec, "euler_deg"), required=False),
        )
        r.done()
        tris = triangle_count(body, sim)
        if tris > MAX_TRIANGLES_PER_ANIMAT:
            r.fail(
                "size",
                f"its mesh at [simulation] mesh_segments = {sim.mesh_segments} / ellipsoid_subdivisions = "
                f"{sim.ellipsoid_subdivisions} has {tris:,} triangles, more than the {MAX_TRIANGLES_PER_ANIMAT:,} "
                "an animat may have: lower the resolution",
            )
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
            **{
                key: r.num(key, default_of(JointSpec, key), required=False, nonneg=True)
                for key in ("stiffness", "damping", "limit_stiffness", "limit_damping")
            },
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
            rest_length=r.num("rest_length", default_of(MuscleSpec, "rest_length"), required=False, positive=True),
            sigma=r.num(
                "sigma", default_of(MuscleSpec, "sigma"), required=kind == "spring", minimum=0.0, maximum=0.999999
            ),
            side=r.int("side", default_of(MuscleSpec, "side"), required=kind == "spring"),
            max_force=r.num(
                "max_force", default_of(MuscleSpec, "max_force"), required=kind == "viscoelastic", nonneg=True
            ),
            rest_length_scale=r.num(
                "rest_length_scale", default_of(MuscleSpec, "rest_length_scale"), required=False, positive=True
            ),
            tension_limit=r.num("tension_limit", default_of(MuscleSpec, "tension_limit"), required=False, minimum=1.0),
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
        model = r.str("model", default_of(DriveSpec, "model"), required=False, choices=DRIVE_MODELS)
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
                intensity_distance=r.num(
                    "intensity_distance", default_of(SensorSpec, "intensity_distance"), required=False, positive=True
                ),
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
        **{
            key: r.int(key, default_of(EvolutionSpec, key), required=False, minimum=1)
            for key in ("subpop_size", "trials", "stagnation", "generations")
        }
    )
    r.done()

    analysis = _analysis(table("analysis", required=False), joint_names, {m.name for m in muscles}, bodies)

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
        analysis=analysis,
    )


def _analysis(r: _Reader, joint_names, muscle_names, bodies) -> AnalysisSpec:
    """The ``[analysis]`` table: names the experiments measure, each checked against the scene."""
    suffix, given = r._get("mirror_suffix", default_of(AnalysisSpec, "mirror_suffix"), False)
    if given and not isinstance(suffix, str):
        r.fail("mirror_suffix", f"must be a string, got {suffix!r}")
    range_joints = r.strings("range_joints", required=False)
    for j in range_joints:
        if j not in joint_names:
            r.fail("range_joints", f"names joint '{j}', which does not exist (joints: {', '.join(joint_names)})")

    def muscles_named(key, names):
        for m in names:
            if f"{m}{suffix}" not in muscle_names:
                r.fail(key, f"'{m}' + mirror_suffix '{suffix}' names no muscle (muscles: {', '.join(muscle_names)})")
        return names

    fold = muscles_named("fold_muscles", r.strings("fold_muscles", required=False))
    kick = muscles_named("kick_muscles", r.strings("kick_muscles", required=False))
    toe = r.str("toe_muscle", default_of(AnalysisSpec, "toe_muscle"), required=False)
    if toe is not None:
        muscles_named("toe_muscle", (toe,))
    tip = r.str("tip_body", default_of(AnalysisSpec, "tip_body"), required=False)
    by_name = {b.name: b for b in bodies}
    if tip is not None and tip not in by_name:
        r.fail("tip_body", f"names body '{tip}', which does not exist (bodies: {', '.join(by_name)})")
    point = r.vec("tip_point", default_of(AnalysisSpec, "tip_point"), required=False)
    if point is not None:
        if tip is None:
            r.fail("tip_point", "needs tip_body (the body in whose frame the point is given)")
        b = by_name[tip]
        half = [(0.5 if b.shape == "box" else 1.0) * e for e in b.size]
        if any(abs(x) > h * (1.0 + 1e-9) for x, h in zip(point, half)):
            r.fail("tip_point", f"{list(point)} lies outside body '{tip}' (its half extents: {half} m)")
    r.done()
    return AnalysisSpec(
        range_joints=range_joints,
        fold_muscles=fold,
        kick_muscles=kick,
        toe_muscle=toe,
        mirror_suffix=suffix,
        tip_body=tip,
        tip_point=point,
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


def check_model_size(scene: Scene, copies: int) -> None:
    """Raises :class:`SceneError` if ``copies`` copies of the animat exceed :data:`MAX_TRIANGLES_PER_MODEL` water
    triangles (a model that would exhaust memory), naming the fields that set its size."""
    per = animat_triangle_count(scene)
    if per * copies > MAX_TRIANGLES_PER_MODEL:
        raise SceneError(
            f"{scene.path}: [simulation] mesh_segments = {scene.simulation.mesh_segments} / ellipsoid_subdivisions = "
            f"{scene.simulation.ellipsoid_subdivisions} give {per:,} triangles an animat; {copies:,} copies "
            f"(subpop_size x trials) would be {per * copies:,}, more than the {MAX_TRIANGLES_PER_MODEL:,} a model may "
            "hold: lower the resolution, --subpop-size or --trials"
        )
