"""Scenes: loading, validation errors, counts, eyes, the frog's legs, replication (issue: animats as scenes)."""

import copy
import dataclasses
import math
import sys

import numpy as np
import pytest

from tests.water_reference import rotate
from warp_animats.animat import Animat
from warp_animats.muscles import moment_arm
from warp_animats.scene import SceneError, available_scenes, load_scene, parse_scene

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


EXPECTED = {
    # bodies, joints, muscles, drives, sensors, inputs, hidden, outputs
    "plate_fish": (6, 5, 6, 0, 2, 9, 9, 3),
    "plate_fish_direct": (6, 5, 0, 5, 2, 9, 9, 5),
    "frog": (9, 8, 18, 0, 2, 6, 14, 9),
}


def short(scene, seconds=1.0, **sim):
    return dataclasses.replace(scene, simulation=dataclasses.replace(scene.simulation, episode_seconds=seconds, **sim))


def test_shipped_scenes_are_the_three_experiments():
    assert set(EXPECTED) <= set(available_scenes())


def test_scenes_are_found_where_a_wheel_installs_them():
    # A wheel puts scenes/ at warp_animats/scenes (package-dir) with only the package-data files: scenes must be
    # looked up in the installed package (not beside warp_animats/), and every shipped scene declared as data.
    import fnmatch
    from pathlib import Path

    import warp_animats.scenes

    from warp_animats.scene import SCENE_DIR

    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    assert Path(warp_animats.scenes.__file__).resolve().parent == SCENE_DIR
    root = Path(__file__).resolve().parent.parent
    globs = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for name in available_scenes():
        assert any(fnmatch.fnmatch(f"{name}.toml", g) for g in globs["warp_animats.scenes"]), name


@pytest.mark.parametrize("name", sorted(EXPECTED))
@pytest.mark.parametrize("copies", [1, 64])
def test_scene_builds_with_declared_counts(name, copies, device):
    scene = load_scene(name)
    nb, nj, nm, nd, ns, ni, nh, no = EXPECTED[name]
    assert (len(scene.bodies), len(scene.joints), len(scene.muscles), len(scene.drives), len(scene.sensors)) == (
        nb,
        nj,
        nm,
        nd,
        ns,
    )
    assert (scene.n_inputs, scene.controller.hidden, scene.n_outputs) == (ni, nh, no)
    a = Animat(scene, copies=copies, device=device)
    w = a.world
    assert w.model.body_count == nb * copies
    assert w.model.hinges_per_copy == nj
    assert w.muscles.muscle_count == nm * copies
    assert w.drives.drive_count == nd * copies
    assert a.eye_count == ns * copies
    per_copy = sum(len(g.faces) for g in a.geometry().bodies)
    assert w.triangles.tri_count == per_copy * copies
    assert a.shape.genome_size == nh * (ni + nh + no + 1) + no


def test_fish_is_neutrally_buoyant_with_muscles_relaxed(device):
    a = Animat(load_scene("plate_fish"), device=device)
    w = a.world
    x0 = w.com_positions()[0].copy()
    w.simulate(10.0, 0.01)  # commands stay at 0.5: every pair at its natural length
    assert np.linalg.norm(w.com_positions()[0] - x0, axis=1).max() < 1e-3


def _eye_world(a, k):
    q = a.world.state.body_q.numpy()[a.scene.body_index(a.scene.sensors[k].body)].astype(np.float64)
    s = a.scene.sensors[k]
    d = np.asarray(s.direction) / np.linalg.norm(s.direction)
    return q[:3] + rotate(q[3:], np.asarray(s.point)), rotate(q[3:], d), rotate(q[3:], np.array([0.0, 0.0, 1.0]))


def test_eye_looking_at_the_light_reads_zero(device):
    scene = load_scene("plate_fish")
    left = scene.sensors[0]
    light = np.asarray(left.point) + 2.0 * np.asarray(left.direction) / np.linalg.norm(left.direction)
    a = Animat(dataclasses.replace(scene, light=tuple(light)), device=device)
    a.eval_eyes(a.world.state.body_q)
    angles = a.eye_angle.numpy()
    assert abs(angles[0]) < 1e-6
    assert angles[1] > 0.5  # the right eye looks 60 degrees away from the left one


def test_eyes_read_opposite_signs_and_match_numpy_when_rotated(device, rng):
    scene = load_scene("plate_fish")
    a = Animat(dataclasses.replace(scene, light=(1.0, 0.4, 0.0)), device=device)
    a.eval_eyes(a.world.state.body_q)
    straight = a.eye_angle.numpy().copy()
    a2 = Animat(dataclasses.replace(scene, light=(1.0, 0.0, 0.0)), device=device)
    a2.eval_eyes(a2.world.state.body_q)
    ahead = a2.eye_angle.numpy()
    assert ahead[0] == pytest.approx(-ahead[1], abs=1e-6) and ahead[0] < 0 < ahead[1]  # symmetric, light ahead
    assert straight[0] > ahead[0] and straight[1] > ahead[1]  # light to the left: both turn toward +
    for _ in range(3):  # rotate the whole animat about a random axis through the origin
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        ang = rng.uniform(-math.pi, math.pi)
        qr = np.r_[math.sin(ang / 2) * axis, math.cos(ang / 2)]
        q = a.world.state.body_q.numpy().astype(np.float64)
        for b in range(q.shape[0]):
            q[b, :3] = rotate(qr, q[b, :3])
            x, y, z, w = qr
            bx, by, bz, bw = q[b, 3:]
            q[b, 3:] = [
                w * bx + x * bw + y * bz - z * by,
                w * by - x * bz + y * bw + z * bx,
                w * bz + x * by - y * bx + z * bw,
                w * bw - x * bx - y * by - z * bz,
            ]
        a.world.state.body_q.assign(q.astype(np.float32))
        a.eval_eyes(a.world.state.body_q)
        for k in range(2):
            p, view, up = _eye_world(a, k)
            to = np.array([1.0, 0.4, 0.0]) - p
            expected = math.atan2(np.cross(view, to) @ up, view @ to)
            d = np.linalg.norm(to)
            assert a.eye_angle.numpy()[k] == pytest.approx(expected, abs=1e-5)  # float32 geometry
            assert a.eye_intensity.numpy()[k] == pytest.approx(1 / (1 + (d / 0.5) ** 2), rel=1e-5)


def _frog_leg_angles(a, commands, seconds=1.5):
    """Final hinge angles and the largest |angle| reached on the way, rad."""
    w = a.world
    w.set_commands(commands)
    peak = np.zeros(w.model.hinges_per_copy)
    for _ in range(round(seconds / a.scene.simulation.dt)):
        w.step(a.scene.simulation.dt)
        peak = np.maximum(peak, np.abs(w.hinge_angles()[0]))
    return w.hinge_angles()[0].copy(), peak


def test_frog_flexors_fold_the_leg_to_its_limits_and_extensors_stretch_it(device):
    scene = load_scene("frog")
    a = Animat(scene, device=device)
    lower = np.radians([j.limits_deg[0] for j in scene.joints])
    upper = np.radians([j.limits_deg[1] for j in scene.joints])
    legs = [scene.joint_index(f"{j}_{s}") for s in "lr" for j in ("hip", "knee", "ankle")]
    flex = np.zeros(9)
    flex[[0, 2, 4]] = 1.0  # hip, knee and ankle flexors at full activation
    q, peak = _frog_leg_angles(a, flex)
    for j in legs:
        name = scene.joints[j].name
        assert q[j] > upper[j] - math.radians(5), f"{name} folded only to {math.degrees(q[j]):.0f} deg"
        # held at the limit; the Gauss-Seidel limit lets a full-force fold overshoot by a few degrees on impact
        assert q[j] < upper[j] + math.radians(1.0), f"{name} rests past its limit"
        assert peak[j] < upper[j] + math.radians(8.0), f"{name} overshot to {math.degrees(peak[j]):.0f} deg"
    ext = np.zeros(9)
    ext[[1, 3, 5]] = 1.0
    q2, _ = _frog_leg_angles(a, ext)
    for j in legs:
        assert q2[j] < math.radians(15), f"{scene.joints[j].name} did not stretch ({math.degrees(q2[j]):.0f} deg)"
        assert q2[j] > lower[j] - math.radians(1.0)
    # both legs move alike (mirror symmetry of the scene); the toes hang free here, so they are left out.
    # 0.01 rad: float32 round-off is not mirror-symmetric and the full-force folds amplify it
    np.testing.assert_allclose(q2[:3], q2[4:7], atol=1e-2)


#: (muscle, joint, sign): sign -1 where the muscle must extend the joint, +1 where it must flex it.
FROG_EXTENSOR_ARMS = (
    ("hip_extensor", "hip", -1),
    ("knee_extensor", "knee", -1),
    ("hip_knee_biarticular", "knee", -1),
    ("hip_knee_biarticular", "hip", +1),  # rectus-like: it flexes the hip while it extends the knee
    ("ankle_extensor", "ankle", -1),
    ("knee_ankle_biarticular", "ankle", -1),
    ("ankle_toe_biarticular", "ankle", -1),
)


def test_frog_extensors_keep_a_useful_moment_arm_up_to_the_folded_limit():
    # 5 mm: a quarter of the flexors' largest arms (~19-20 mm), 0.75 mN m at full force. A straight path segment
    # between points fixed on the two bodies keeps at most ~0.25x the distance of its nearer end from the joint
    # over a 150 deg sweep, so the knee and ankle extensors insert on ~21 mm levers (5.4 mm at 150 deg); the old
    # pulleys at the joint gave 1.6-2.1 mm of the wrong (flexing) sign at the fold, and 1.7 mm at the folded hip.
    min_arm = 0.005
    scene = load_scene("frog")
    for muscle, joint, sign in FROG_EXTENSOR_ARMS:
        upper = next(j.limits_deg[1] for j in scene.joints if j.name == f"{joint}_l")
        angles = np.arange(0.0, upper + 1e-9, 2.5)  # from stretched to the folded limit (hip 100, knee/ankle 150)
        left = np.array([moment_arm(scene, f"{muscle}_l", f"{joint}_l", a) for a in angles])
        right = np.array([moment_arm(scene, f"{muscle}_r", f"{joint}_r", a) for a in angles])
        np.testing.assert_allclose(right, left, atol=1e-9, err_msg=f"{muscle}: the legs are not mirror images")
        worst = float(np.min(sign * left))
        at = angles[int(np.argmin(sign * left))]
        assert worst >= min_arm, f"{muscle} about {joint}: arm {1000 * worst:.1f} mm at {at:g} deg"


@pytest.mark.parametrize(
    ("output", "joint"),
    [("knee extensor", "knee"), ("hip-knee biarticular", "knee"), ("ankle extensor", "ankle"), ("hip extensor", "hip")],
)
def test_frog_extensor_alone_unfolds_a_folded_leg(output, joint, device):
    scene = load_scene("frog")
    a = Animat(scene, device=device)
    outputs = list(scene.controller.outputs)
    flex = np.zeros(len(outputs))
    flex[[outputs.index(n) for n in ("hip flexor", "knee flexor", "ankle flexor")]] = 1.0
    q, _ = _frog_leg_angles(a, flex, seconds=1.0)
    alone = np.zeros(len(outputs))
    alone[outputs.index(output)] = 1.0
    q2, _ = _frog_leg_angles(a, alone, seconds=1.0)
    for s in "lr":
        j = scene.joint_index(f"{joint}_{s}")
        # the fold reaches its limit (within 10 deg: 90 hip, 140 knee and ankle) ...
        assert q[j] > math.radians(scene.joints[j].limits_deg[1] - 10.0)
        # ... and the muscle alone brings the joint below 45 deg, under a third of the knee's and ankle's range
        # (the old pulleys left the knee at its 150 deg limit: their arm flexes it there); measured -5 to -10 deg
        assert q2[j] < math.radians(45.0), f"{output}: {joint}_{s} still at {math.degrees(q2[j]):.0f} deg"


def test_hinge_angles_are_a_new_array_each_call(device):
    """A caller that keeps the angles of each step keeps each step's (``numpy()`` on the CPU is a view of a buffer
    the next call overwrites)."""
    a = Animat(load_scene("plate_fish"), device=device)
    w = a.world
    w.set_commands(np.ones((1, 3)))
    first = w.hinge_angles()
    kept = first.copy()
    for _ in range(20):
        w.step(a.scene.simulation.dt)
    second = w.hinge_angles()
    assert not np.array_equal(second, kept)  # the fish moved
    assert np.array_equal(first, kept)  # and the first call's array did not


def test_replicated_copies_move_like_a_single_copy(device):
    scene = load_scene("plate_fish")
    one = Animat(scene, copies=1, device=device)
    many = Animat(scene, copies=5, device=device)
    cmds = np.linspace(0.1, 0.9, 15).reshape(5, 3)
    many.world.set_commands(cmds)
    traj_many = []
    for _ in range(100):
        many.world.step(scene.simulation.dt)
    traj_many = many.world.state.body_q.numpy().reshape(5, 6, 7)
    for c in range(5):
        one = Animat(scene, copies=1, device=device)
        one.world.set_commands(cmds[c : c + 1])
        for _ in range(100):
            one.world.step(scene.simulation.dt)
        np.testing.assert_array_equal(one.world.state.body_q.numpy(), traj_many[c])


# -- bad scene files -------------------------------------------------------------------------------------------------


@pytest.fixture
def fish_data():
    from warp_animats.scene import scene_path

    return tomllib.loads(scene_path("plate_fish").read_text())


def _expect(data, *patterns, tmp_path):
    path = tmp_path / "bad.toml"
    with pytest.raises(SceneError) as err:
        parse_scene(data, file=str(path))
    msg = str(err.value)
    assert str(path) in msg
    for p in patterns:
        assert p in msg, msg
    return msg


def test_missing_key(fish_data, tmp_path):
    del fish_data["bodies"][2]["density"]
    _expect(fish_data, "[[bodies]] 'plate3'", "field 'density'", "missing", tmp_path=tmp_path)


def test_unknown_key(fish_data, tmp_path):
    fish_data["joints"][0]["stifness"] = 1.0
    _expect(fish_data, "[[joints]] 'j1'", "field 'stifness'", "not a known field", tmp_path=tmp_path)


def test_wrong_type(fish_data, tmp_path):
    fish_data["simulation"]["substeps"] = "eight"
    _expect(fish_data, "[simulation]", "field 'substeps'", "integer", tmp_path=tmp_path)


def test_reference_to_missing_body(fish_data, tmp_path):
    fish_data["muscles"][0]["path"][1]["body"] = "plate9"
    _expect(fish_data, "[[muscles]] 'pair_a_act'", "field 'body'", "plate9", "does not exist", tmp_path=tmp_path)


@pytest.mark.parametrize("field, value", [("size", [0.04, 0.0, 0.03]), ("density", -1000.0)])
def test_non_positive_size_or_density(fish_data, field, value, tmp_path):
    fish_data["bodies"][1][field] = value
    _expect(fish_data, "[[bodies]] 'plate2'", f"field '{field}'", "positive", tmp_path=tmp_path)


def test_joint_limits_min_above_max(fish_data, tmp_path):
    fish_data["joints"][3]["limits_deg"] = [30.0, -30.0]
    _expect(fish_data, "[[joints]] 'j4'", "field 'limits_deg'", "above upper", tmp_path=tmp_path)


def test_other_structural_errors(fish_data, tmp_path):
    d = copy.deepcopy(fish_data)
    d["controller"]["inputs"][0] = "nose.angle"
    _expect(d, "[controller]", "field 'inputs'", "nose.angle", tmp_path=tmp_path)
    d = copy.deepcopy(fish_data)
    d["muscles"][0]["command"] = 7
    _expect(d, "'pair_a_act'", "field 'command'", "not an output index", tmp_path=tmp_path)
    d = copy.deepcopy(fish_data)
    d["muscles"][0]["sigma"] = 1.5
    _expect(d, "'pair_a_act'", "field 'sigma'", tmp_path=tmp_path)
    d = copy.deepcopy(fish_data)
    del d["joints"][4]
    _expect(d, "'plate6'", "not connected", tmp_path=tmp_path)
    d = copy.deepcopy(fish_data)
    d["wrong_table"] = {}
    _expect(d, "top level", "wrong_table", tmp_path=tmp_path)


def test_unknown_scene_name_lists_the_shipped_ones():
    with pytest.raises(SceneError, match=r"unknown scene 'salmon'.*plate_fish"):
        load_scene("salmon")


def test_invalid_toml_names_the_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[scene\nname = 'x'")
    with pytest.raises(SceneError, match=r"broken\.toml: not valid TOML"):
        load_scene(p)


def test_soft_joint_limits_are_read_and_checked(fish_data, tmp_path):
    d = copy.deepcopy(fish_data)
    d["joints"][0]["limit_stiffness"] = 0.05
    d["joints"][0]["limit_damping"] = 1e-5
    joint = parse_scene(d, file=str(tmp_path / "soft.toml")).joints[0]
    assert (joint.limit_stiffness, joint.limit_damping) == (0.05, 1e-5)
    d["joints"][0]["limit_damping"] = -1.0
    _expect(d, "[[joints]] 'j1'", "field 'limit_damping'", tmp_path=tmp_path)


def test_a_step_too_coarse_for_a_hinge_spring_names_the_hinge_and_the_fix():
    from warp_animats.rollout import Evaluator

    scene = load_scene("plate_fish")
    coarse = dataclasses.replace(scene, simulation=dataclasses.replace(scene.simulation, dt=0.04, substeps=1))
    # j1's passive spring (1e-3 N m/rad on plates of ~4e-7 kg m^2 reduced inertia) is explicit: stable up to ~20 ms
    with pytest.raises(ValueError, match=r"scene 'plate_fish': hinge 'j1'.*too stiff for the time step 0.04 s"):
        Evaluator(coarse, capacity=1, device="cpu")


def test_drive_model_and_joint_damping_are_read_checked_and_built(tmp_path):
    from warp_animats.animat import scene_definitions
    from warp_animats.scene import scene_path

    data = tomllib.loads(scene_path("plate_fish_direct").read_text())
    # an older scene file (no model, no damping) keeps its meaning: compliant servos, no damping
    _, hinges, _, _ = scene_definitions(parse_scene(copy.deepcopy(data), file="direct.toml"))
    assert all(h.servo and h.drive_kd == 0.0 for h in hinges)

    d = copy.deepcopy(data)
    d["drives"][1]["model"] = "explicit"
    d["joints"][1]["damping"] = 2e-5
    scene = parse_scene(d, file="direct.toml")
    assert scene.drives[1].model == "explicit" and scene.joints[1].damping == 2e-5
    _, hinges, _, _ = scene_definitions(scene)
    assert [h.servo for h in hinges] == [True, False, True, True, True]  # j2's drive is an explicit torque
    assert [h.drive_kd for h in hinges] == [0.0, 2e-5, 0.0, 0.0, 0.0]
    assert hinges[1].drive_ke == hinges[0].drive_ke == 0.02  # the same stiffness either way

    d["drives"][1]["model"] = "stiff"
    _expect(d, "[[drives]] entry 2", "field 'model'", "compliant", "explicit", tmp_path=tmp_path)
    d["drives"][1]["model"] = "explicit"
    d["joints"][1]["damping"] = -1e-5
    _expect(d, "[[joints]] 'j2'", "field 'damping'", tmp_path=tmp_path)


def test_muscle_tension_limit_is_read_checked_and_built(fish_data, tmp_path):
    from warp_animats.scene import scene_path

    frog = tomllib.loads(scene_path("frog").read_text())
    frog["muscles"][0]["tension_limit"] = 1.8
    scene = parse_scene(frog, file=str(tmp_path / "frog.toml"))
    assert scene.muscles[0].tension_limit == 1.8 and scene.muscles[1].tension_limit is None
    arrays = Animat(scene, device="cpu").world.muscles
    # 0: no limit on the device
    np.testing.assert_array_equal(arrays.muscle_tension_limit.numpy()[:2], np.float32([1.8, 0.0]))
    frog["muscles"][0]["tension_limit"] = 0.9
    _expect(frog, "[[muscles]] 'hip_flexor_l'", "field 'tension_limit'", ">= 1.0", tmp_path=tmp_path)
    fish_data["muscles"][0]["tension_limit"] = 2.0
    _expect(fish_data, "'pair_a_act'", "field 'tension_limit'", "viscoelastic muscles only", tmp_path=tmp_path)


def test_the_reproductions_capped_frog_is_the_shipped_frog_but_for_the_cap():
    # docs/experiments/scenes/frog_tension_limit.toml copies scenes/frog.toml; an edit of the frog must reach it
    from pathlib import Path

    variant = load_scene(Path(__file__).parent.parent / "docs/experiments/scenes/frog_tension_limit.toml")
    assert {m.tension_limit for m in variant.muscles} == {1.8}
    uncapped = dataclasses.replace(
        variant,
        name="frog",
        description=load_scene("frog").description,
        path=load_scene("frog").path,
        muscles=tuple(dataclasses.replace(m, tension_limit=None) for m in variant.muscles),
    )
    assert uncapped == load_scene("frog")


def test_the_reproductions_explicit_direct_fish_is_the_shipped_one_but_for_the_drive_model():
    # docs/experiments/scenes/plate_fish_direct_explicit.toml copies scenes/plate_fish_direct.toml
    from pathlib import Path

    shipped = load_scene("plate_fish_direct")
    variant = load_scene(Path(__file__).parent.parent / "docs/experiments/scenes/plate_fish_direct_explicit.toml")
    assert {d.model for d in variant.drives} == {"explicit"} and {d.model for d in shipped.drives} == {"compliant"}
    compliant = dataclasses.replace(
        variant, path=shipped.path, drives=tuple(dataclasses.replace(d, model="compliant") for d in variant.drives)
    )
    assert compliant == shipped
