"""Figures of a run and of a rollout: PNG files of the fixed sizes, not blank, from strings or numbers."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from matplotlib.image import imread
from synthetic_rollout import LIGHT, make_geometry, make_log_rows, make_recording

from warp_animats import figures
from warp_animats.figures import (
    FIGURE_FILES,
    FIGURE_PIXELS,
    plot_commands,
    plot_fitness,
    plot_joint_angles,
    plot_snapshots,
    write_figures,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def rollout():
    geometry = make_geometry()
    return geometry, make_recording(geometry)


def assert_figure(path, name: str) -> None:
    """``path`` is a PNG of the size of figure ``name`` with a real drawing on it."""
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = imread(path)
    width, height = FIGURE_PIXELS[name]
    assert image.shape[:2] == (height, width)
    rgb = image[..., :3]
    assert rgb.std() > 0.05
    non_white = np.mean(np.any(rgb < 0.95, axis=-1))
    assert 0.02 < non_white < 0.9, non_white


def test_write_figures_writes_every_figure(rollout, tmp_path):
    geometry, recording = rollout
    folder = tmp_path / "figs" / "nested"
    paths = write_figures(folder, geometry, recording, make_log_rows())
    assert [p.name for p in paths] == ["fitness.png", "joint_angles.png", "snapshots.png", "commands.png"]
    for path, name in zip(paths, ("fitness", "joint_angles", "snapshots", "commands")):
        assert path.parent == folder and path.name == FIGURE_FILES[name]
        assert_figure(path, name)


def test_write_figures_without_log_skips_fitness(rollout, tmp_path):
    geometry, recording = rollout
    paths = write_figures(tmp_path, geometry, recording, index=1)
    assert [p.name for p in paths] == ["joint_angles.png", "snapshots.png", "commands.png"]
    assert not (tmp_path / "fitness.png").exists()


def test_fitness_from_csv_strings_with_a_lesion_round(tmp_path):
    rows = make_log_rows(12)
    lesion = dict(rows[5], kind="lesion", best=99.0, mean=99.0, worst=99.0, delta_coding=True)
    rows = [{**r, "kind": "generation"} for r in rows[:6]] + [lesion] + [{**r, "kind": "generation"} for r in rows[6:]]
    log = tmp_path / "log.csv"
    with log.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with log.open(newline="") as f:
        text_rows = list(csv.DictReader(f))
    assert text_rows[0]["delta_coding"] == "False"
    out = plot_fitness(tmp_path / "fitness.png", text_rows, minimize=False, title="from csv")
    assert_figure(out, "fitness")


def test_fitness_rejects_empty_or_incomplete_logs(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        plot_fitness(tmp_path / "f.png", [])
    with pytest.raises(ValueError, match="best_so_far"):
        plot_fitness(tmp_path / "f.png", [{"generation": 1, "best": 1.0, "mean": 2.0, "delta_coding": False}])


@pytest.mark.parametrize(("relative", "body_yaw"), [(True, None), (False, True), (True, False)])
def test_joint_angles_variants_have_the_fixed_size(rollout, tmp_path, relative, body_yaw):
    geometry, recording = rollout
    out = plot_joint_angles(
        tmp_path / "joints.png", geometry, recording, index=1, relative_to_line=relative, body_yaw=body_yaw
    )
    assert_figure(out, "joint_angles")


def test_body_yaw_is_the_heading_of_each_plate(rollout):
    geometry, recording = rollout
    # body 0 is yawed by psi = 0.3 sin(w t), then pitched by theta (which keeps its heading); body i turns by the
    # summed hinge angle H about its own, pitched z axis: its x axis is Rz(psi) (cos H cos theta, sin H, .)
    w = 2.0 * np.pi * 1.5
    t = recording.time
    psi, theta = 0.3 * np.sin(w * t)[:, None], 0.1 * np.sin(0.5 * w * t)[:, None]
    turn = np.concatenate([np.zeros((t.shape[0], 1)), np.cumsum(recording.hinge_q[:, 0], axis=1)], axis=1)
    heading = psi + np.arctan2(np.sin(turn), np.cos(turn) * np.cos(theta))
    yaw = figures._body_yaw(geometry, recording.body_q[:, 0], relative_to_line=False)
    np.testing.assert_allclose(yaw, heading, atol=1e-12)
    line = math.atan2(LIGHT[1] - geometry.start[1], LIGHT[0] - geometry.start[0])
    relative = figures._body_yaw(geometry, recording.body_q[:, 0], relative_to_line=True)
    np.testing.assert_allclose(relative, heading - line, atol=1e-12)


def test_snapshots_and_commands_options(rollout, tmp_path):
    geometry, recording = rollout
    assert_figure(plot_snapshots(tmp_path / "s1.png", geometry, recording, index=1, n=1), "snapshots")
    short = make_recording(geometry, steps=5)
    assert_figure(plot_snapshots(tmp_path / "s5.png", geometry, short, n=50), "snapshots")  # capped at T = 5
    assert_figure(plot_commands(tmp_path / "c.png", geometry, recording, index=1), "commands")


def test_bad_index_or_count_raise(rollout, tmp_path):
    geometry, recording = rollout
    with pytest.raises(ValueError, match="index"):
        plot_commands(tmp_path / "c.png", geometry, recording, index=2)
    with pytest.raises(ValueError, match="n must be"):
        plot_snapshots(tmp_path / "s.png", geometry, recording, n=0)
    with pytest.raises(ValueError, match=r"recording\.hinge_q"):
        bad = make_recording(geometry)
        bad.hinge_q = bad.hinge_q[..., :1]
        plot_joint_angles(tmp_path / "j.png", geometry, bad)
