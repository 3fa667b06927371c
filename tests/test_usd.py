"""USD export of a recorded rollout: stage layout, time samples, transforms, metadata, validation and safety."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom
from synthetic_rollout import make_geometry, make_recording, quat_rotate

import warp_animats
from warp_animats.usd_export import export_rollout, validate_stage


@pytest.fixture(scope="module")
def rollout():
    geometry = make_geometry()
    return geometry, make_recording(geometry)


@pytest.fixture(scope="module", params=[".usda", ".usdc"])
def exported(request, rollout, tmp_path_factory):
    geometry, recording = rollout
    path = tmp_path_factory.mktemp("usd") / f"rollout{request.param}"
    out = export_rollout(path, geometry, recording, metadata={"run": "unit-test", "trials": [1, 2, 3]})
    return out, Usd.Stage.Open(str(out))


def _recorded_matrix(q7: np.ndarray) -> np.ndarray:
    """Column-vector 4x4 of a recorded transform (p, quat xyzw)."""
    m = np.eye(4)
    m[:3, :3] = quat_rotate(np.broadcast_to(q7[3:], (3, 4)), np.eye(3)).T  # columns: images of the axes
    m[:3, 3] = q7[:3]
    return m


def _usd_matrix(prim, t: float) -> np.ndarray:
    """Column-vector 4x4 of a prim's local-to-world transform at time code ``t`` (Gf is row-vector)."""
    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(t))).T


def test_file_encoding_follows_the_extension(exported):
    path, _ = exported
    head = path.read_bytes()[:8]
    assert head.startswith(b"#usda") if path.suffix == ".usda" else head.startswith(b"PXR-USDC")


def test_stage_metadata(exported, rollout):
    _, stage = exported
    _, recording = rollout
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(20.0)
    assert stage.GetFramesPerSecond() == pytest.approx(20.0)
    assert stage.GetStartTimeCode() == 0.0
    assert stage.GetEndTimeCode() == recording.steps - 1
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")


def test_prims_exist(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    expected = ["/World", "/World/Water"]
    for r in range(recording.copies.shape[0]):
        root = f"/World/Animat_{r}"
        expected += [f"{root}/Bodies/{b.name}/Mesh" for b in geometry.bodies]
        expected += [f"{root}/Muscles/{m.name}" for m in geometry.muscles]
        expected += [f"{root}/Bodies/plate_0/{e.name}/Ball" for e in geometry.eyes]
        expected += [f"{root}/Path", f"{root}/Light/Marker", f"{root}/Light/Emitter"]
    for p in expected:
        assert stage.GetPrimAtPath(p).IsValid(), p
    assert stage.GetPrimAtPath("/World/Animat_0/Light/Emitter").GetTypeName() == "SphereLight"
    assert stage.GetPrimAtPath("/World/Animat_0/Light/Marker").GetTypeName() == "Sphere"
    assert stage.GetPrimAtPath("/World/Animat_0/Path").GetTypeName() == "BasisCurves"


def test_body_transforms_equal_the_recording_at_every_sample(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    offsets = list(stage.GetPrimAtPath("/World").GetCustomDataByKey("lane_offsets"))
    assert offsets[0] == 0.0 and offsets[1] > 0.0
    for r in range(2):
        for i, body in enumerate(geometry.bodies):
            prim = stage.GetPrimAtPath(f"/World/Animat_{r}/Bodies/{body.name}")
            (op,) = UsdGeom.Xformable(prim).GetOrderedXformOps()
            assert op.GetAttr().GetTimeSamples() == list(range(recording.steps))
            for k in (0, 1, 7, recording.steps - 1):
                want = _recorded_matrix(recording.body_q[k, r, i])
                want[1, 3] += offsets[r]
                np.testing.assert_allclose(_usd_matrix(prim, k), want, atol=1e-5)


def test_meshes_are_the_physics_triangles(exported, rollout):
    _, stage = exported
    geometry, _ = rollout
    for body in geometry.bodies:
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/Animat_1/Bodies/{body.name}/Mesh"))
        np.testing.assert_allclose(np.array(mesh.GetPointsAttr().Get()), body.vertices, atol=1e-7)
        np.testing.assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()), body.faces.ravel())
        assert set(mesh.GetFaceVertexCountsAttr().Get()) == {3}
        assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        lo, hi = (np.array(v) for v in mesh.GetExtentAttr().Get())
        np.testing.assert_allclose(lo, body.vertices.min(0), atol=1e-7)
        np.testing.assert_allclose(hi, body.vertices.max(0), atol=1e-7)


def test_eyes_follow_their_body(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    eye = geometry.eyes[0]
    prim = stage.GetPrimAtPath(f"/World/Animat_0/Bodies/plate_0/{eye.name}/Ball")
    for k in (0, 9):
        want = _recorded_matrix(recording.body_q[k, 0, 0]) @ np.append(eye.point, 1.0)
        np.testing.assert_allclose(_usd_matrix(prim, k)[:, 3], want, atol=1e-6)


def test_muscles_are_world_paths_with_time_sampled_primvars(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    muscle = geometry.muscles[2]  # origin, via point, insertion
    curve = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/World/Animat_0/Muscles/{muscle.name}"))
    assert curve.GetTypeAttr().Get() == UsdGeom.Tokens.linear
    assert list(curve.GetCurveVertexCountsAttr().Get()) == [3]
    assert len(curve.GetPointsAttr().GetTimeSamples()) == recording.steps
    primvars = UsdGeom.PrimvarsAPI(curve)
    for k in (0, 5, 19):
        pts = np.array(curve.GetPointsAttr().Get(k))
        for j, (b, x) in enumerate(muscle.path):
            want = _recorded_matrix(recording.body_q[k, 0, b]) @ np.append(x, 1.0)
            np.testing.assert_allclose(pts[j], want[:3], atol=1e-6)
        s = recording.command[k, 0, muscle.command]
        assert primvars.GetPrimvar("command").Get(k) == pytest.approx(s, abs=1e-6)
        assert primvars.GetPrimvar("force").Get(k) == pytest.approx(recording.muscle_force[k, 0, 2], rel=1e-6)
        assert primvars.GetPrimvar("command").GetInterpolation() == UsdGeom.Tokens.constant
        red, _, blue = curve.GetDisplayColorPrimvar().Get(k)[0]
        assert (red > blue) == (s > 0.5)
    # lengths of the exported polyline equal the recorded muscle lengths
    pts = np.array(curve.GetPointsAttr().Get(11))
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert length == pytest.approx(recording.muscle_length[11, 0, 2], rel=1e-5)


def test_light_path_and_water(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    marker = stage.GetPrimAtPath("/World/Animat_0/Light/Marker")
    np.testing.assert_allclose(_usd_matrix(marker, 0)[:3, 3], geometry.light, atol=1e-9)
    path = np.array(UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Animat_0/Path")).GetPointsAttr().Get())
    np.testing.assert_allclose(path, recording.position[:, 0], atol=1e-6)
    water = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Water"))
    np.testing.assert_allclose(np.array(water.GetPointsAttr().Get())[:, 2], geometry.surface_height, atol=1e-7)
    assert 0.0 < water.GetDisplayOpacityAttr().Get()[0] < 1.0


def test_world_custom_data(exported, rollout):
    _, stage = exported
    geometry, recording = rollout
    data = stage.GetPrimAtPath("/World").GetCustomData()
    assert data["scene"] == geometry.scene
    assert data["seed"] == 7 and data["generation"] == 3
    assert data["package_version"] == warp_animats.__version__
    np.testing.assert_allclose(list(data["fitness"]), recording.fitness)
    assert list(data["copies"]) == [0, 3]
    assert data["run"] == "unit-test" and list(data["trials"]) == [1, 2, 3]
    assert json.loads(data["metadata_json"])["run"] == "unit-test"
    lane = stage.GetPrimAtPath("/World/Animat_1")
    assert lane.GetCustomData()["batch_copy"] == 3
    assert lane.GetCustomData()["fitness"] == pytest.approx(recording.fitness[1])
    np.testing.assert_allclose(lane.GetAttribute("warp_animats:distance").Get(6), recording.distance[6, 1], rtol=1e-6)
    np.testing.assert_allclose(lane.GetAttribute("warp_animats:sensors").Get(6), recording.sensors[6, 1], rtol=1e-6)


def test_validators_find_no_errors(exported):
    path, _ = exported
    assert validate_stage(path, include_warnings=True) == []


def test_validate_stage_reports_errors(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Mesh.Define(stage, "/A/M")
    UsdGeom.Mesh.Define(stage, "/A/M/Nested")
    stage.GetRootLayer().Save()
    errors = validate_stage(tmp_path / "bad.usda")
    assert any("InvalidNestedGprims" in e for e in errors)
    assert any("MissingDefaultPrim" in e for e in errors)


def test_selected_copies_spacing_and_ascii_usd(rollout, tmp_path):
    geometry, recording = rollout
    out = export_rollout(tmp_path / "one.usd", geometry, recording, copies=[1], spacing=0.0, ascii=True)
    assert out.read_bytes().startswith(b"#usda")
    stage = Usd.Stage.Open(str(out))
    assert not stage.GetPrimAtPath("/World/Animat_0").IsValid()
    prim = stage.GetPrimAtPath(f"/World/Animat_1/Bodies/{geometry.bodies[2].name}")
    np.testing.assert_allclose(_usd_matrix(prim, 4), _recorded_matrix(recording.body_q[4, 1, 2]), atol=1e-5)
    no_water = dataclasses.replace(geometry, surface_height=None)
    stage = Usd.Stage.Open(str(export_rollout(tmp_path / "dry.usdc", no_water, recording)))
    assert not stage.GetPrimAtPath("/World/Water").IsValid()


def test_overwrite_is_refused_and_leaves_the_file_untouched(rollout, tmp_path):
    geometry, recording = rollout
    path = tmp_path / "keep.usda"
    export_rollout(path, geometry, recording, metadata={"version_of_file": 1})
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match=r"keep\.usda.*overwrite=True"):
        export_rollout(path, geometry, recording, metadata={"version_of_file": 2})
    assert path.read_bytes() == before
    stage = Usd.Stage.Open(str(path))  # a stage open in this process sees the replacement (its layer is reloaded)
    export_rollout(path, geometry, recording, metadata={"version_of_file": 2}, overwrite=True)
    assert stage.GetPrimAtPath("/World").GetCustomDataByKey("version_of_file") == 2
    assert path.read_bytes() != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.usda"]  # no temporary files left


def test_bad_inputs_raise_value_errors_naming_the_field(rollout, tmp_path):
    geometry, recording = rollout
    out = tmp_path / "x.usda"
    cases = {
        "body_q": dataclasses.replace(recording, body_q=recording.body_q[:, :, :2]),
        "muscle_force": dataclasses.replace(recording, muscle_force=recording.muscle_force[..., :2]),
        "muscle_length": dataclasses.replace(recording, muscle_length=recording.muscle_length[:-1]),
        "hinge_q": dataclasses.replace(recording, hinge_q=recording.hinge_q[..., :1]),
        "command": dataclasses.replace(recording, command=recording.command[..., :1]),
        "time": dataclasses.replace(recording, time=recording.time**2),
        "sensors": dataclasses.replace(recording, sensors=recording.sensors[0]),
        "fitness": dataclasses.replace(recording, fitness=recording.fitness[:1]),
    }
    for field, bad in cases.items():
        with pytest.raises(ValueError, match=f"recording.{field}"):
            export_rollout(out, geometry, bad)
    for copies in ([2], [0, 0], [0.5], []):
        with pytest.raises(ValueError, match="copies"):
            export_rollout(out, geometry, recording, copies=copies)
    with pytest.raises(ValueError, match="spacing"):
        export_rollout(out, geometry, recording, spacing=-1.0)
    with pytest.raises(ValueError, match="set by the exporter"):
        export_rollout(out, geometry, recording, metadata={"fitness": 1.0})
    with pytest.raises(ValueError, match=r"\.usda"):
        export_rollout(out, geometry, recording, ascii=False)
    with pytest.raises(ValueError, match="must end in"):
        export_rollout(tmp_path / "x.obj", geometry, recording)
    with pytest.raises(ValueError, match="JSON"):
        export_rollout(out, geometry, recording, metadata={"obj": object()})
    assert not out.exists()


def test_a_diverged_copy_is_refused_but_the_others_export(rollout, tmp_path):
    geometry, recording = rollout
    body_q = recording.body_q.copy()
    body_q[12:, 1] = np.nan  # copy 1 blew up at sample 12
    length = recording.muscle_length.copy()
    length[3:, 0] = np.nan  # signals may be NaN: they are stored as they are
    diverged = dataclasses.replace(recording, body_q=body_q, muscle_length=length)
    with pytest.raises(ValueError, match=r"body_q of copy 1 is NaN or inf at sample 12"):
        export_rollout(tmp_path / "all.usda", geometry, diverged)
    out = export_rollout(tmp_path / "first.usda", geometry, diverged, copies=[0])
    stage = Usd.Stage.Open(str(out))
    curve = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/World/Animat_0/Muscles/{geometry.muscles[0].name}"))
    assert np.isnan(UsdGeom.PrimvarsAPI(curve).GetPrimvar("length").Get(5))
    assert validate_stage(out) == []
