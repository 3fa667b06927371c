"""The main job: scripts/run_esp.py end to end, resume after SIGKILL, and clear errors (issue: the main job)."""

import csv
import importlib.util
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = str(ROOT / "scripts" / "run_esp.py")
# short and small: 3-4 generations of 4 x 2 networks, 0.5 s episodes
# on the CPU device even where a GPU is present: the comparisons below are bit for bit against CPU-made references
SMALL = ["--subpop-size", "4", "--trials", "2", "--stagnation", "2", "--episode-seconds", "0.5", "--workers", "1"]
SMALL += ["--device", "cpu"]


def run_script(*args, timeout=600, **kw):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run(
        [sys.executable, SCRIPT, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=kw.get("cwd", ROOT),
    )


def read_log(folder):
    with open(folder / "log.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_end_to_end_run_writes_a_complete_results_folder(tmp_path):
    out = tmp_path / "run"
    res = run_script("--generations", "3", "--out", str(out), "--quiet", *SMALL)
    assert res.returncode == 0, res.stderr
    assert "best fitness" in res.stdout and str(out) in res.stdout
    rows = read_log(out)
    assert [int(r["generation"]) for r in rows] == [1, 2, 3]
    best_so_far = [float(r["best_so_far"]) for r in rows]
    assert all(b <= a for a, b in itertools.pairwise(best_so_far))  # minimised: never gets worse
    assert [int(r["evaluations"]) for r in rows] == [8, 16, 24]
    for name in (
        "config.json",
        "scene.toml",
        "best.npz",
        "summary.json",
        "best_rollout.usdc",
        "fitness.png",
        "joint_angles.png",
        "snapshots.png",
        "commands.png",
        "checkpoint.npz",
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["generations"] == 3 and summary["evaluations"] == 24
    assert summary["best_fitness"] == pytest.approx(best_so_far[-1])
    assert summary["best_fitness_rerun"] == pytest.approx(summary["best_fitness"], rel=1e-6)
    assert summary["env_steps_per_second"] > 0
    config = json.loads((out / "config.json").read_text())
    assert config["run"]["subpop_size"] == 4 and "warp" in config["versions"]
    # the saved network re-simulates into a USD stage
    exp = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "export_usd.py"), str(out), "--out", str(tmp_path / "again.usda")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert exp.returncode == 0, exp.stderr
    assert (tmp_path / "again.usda").read_text().startswith("#usda")
    exp2 = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "export_usd.py"), str(out), "--out", str(tmp_path / "again.usda")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert exp2.returncode == 2 and "already exists" in exp2.stderr


def _strip_seconds(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


@pytest.mark.slow
def test_resume_after_sigkill_matches_an_uninterrupted_run(tmp_path):
    # with random start headings: a resume must draw the same starts as the uninterrupted run; 8 generations of 2-s
    # episodes (~0.1 s each since 0.6.0), so that the kill after the second checkpoint lands before the last one
    gens = ["--generations", "8", "--no-usd", "--quiet", "--heading-jitter", "30", *SMALL, "--episode-seconds", "2"]
    full = tmp_path / "full"
    assert run_script(*gens, "--out", str(full)).returncode == 0
    killed = tmp_path / "killed"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, SCRIPT, *gens, "--out", str(killed)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline:  # kill as soon as generation 2 is checkpointed
        if (killed / "log.csv").exists() and len(read_log(killed)) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(read_log(killed))
    assert 2 <= done < 8, f"killed too late ({done} generations done)"
    res = run_script("--resume", str(killed), "--quiet")
    assert res.returncode == 0, res.stderr
    assert _strip_seconds(read_log(killed)) == _strip_seconds(read_log(full))
    with np.load(killed / "best.npz") as a, np.load(full / "best.npz") as b:
        np.testing.assert_array_equal(a["genome"], b["genome"])
    assert json.loads((killed / "config.json").read_text())["run"]["heading_jitter_deg"] == 30.0
    # and the starts do reach the episodes: the same first generation from the fixed start scores otherwise
    plain = tmp_path / "plain"
    fixed = [a for a in gens if a not in ("--heading-jitter", "30")]
    assert run_script(*fixed, "--generations", "1", "--out", str(plain)).returncode == 0
    assert read_log(plain)[0]["mean"] != read_log(full)[0]["mean"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scene", "salmon"], "unknown scene 'salmon'"),
        (["--generations", "-3"], "--generations: must be a positive integer"),
        (["--episode-seconds", "0"], "--episode-seconds"),
        (["--heading-jitter", "-5"], "--heading-jitter: must be between 0 and 180 degrees"),
        (["--evolve-muscle", "stiffness", "5", "1"], "--evolve-muscle: muscle gene 'stiffness': needs 0 <= low"),
        (["--evolve-muscle", "stiffness", "0", "x"], "--evolve-muscle stiffness 0 x: LOW and HIGH must be numbers"),
        (["--evolve-muscle", "damping", "0", "1", "--evolve-muscle", "damping", "0", "2"], "'damping' is given twice"),
        (["--scene", "plate_fish_direct", "--evolve-muscle", "damping", "0", "1"], "'plate_fish_direct' has no mus"),
        (["--scene", "frog", "--step-multiple", "5"], "step_multiple 5 must divide scene 'frog''s substeps"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message, tmp_path):
    res = run_script(*args, "--out", str(tmp_path / "x"))
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "CUDA" not in ln]
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "x").exists()


def test_unwritable_out_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = run_script("--out", str(blocker / "sub"), "--generations", "1")
    assert res.returncode == 2 and "not writable" in res.stderr and "Traceback" not in res.stderr
    assert blocker.read_text() == "not a folder"


def test_existing_results_are_never_overwritten(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "log.csv").write_text("precious")
    res = run_script("--out", str(out), "--generations", "1")
    assert res.returncode == 2 and "already exists" in res.stderr
    assert (out / "log.csv").read_text() == "precious"


def test_resume_of_a_folder_that_is_not_a_run(tmp_path):
    res = run_script("--resume", str(tmp_path))
    assert res.returncode == 2 and "not a run folder" in res.stderr and "Traceback" not in res.stderr


def test_resume_of_a_corrupted_checkpoint(tmp_path):
    out = tmp_path / "run"
    assert run_script("--generations", "1", "--out", str(out), "--no-usd", "--quiet", *SMALL).returncode == 0
    good = (out / "checkpoint.npz").read_bytes()
    (out / "checkpoint.npz").write_bytes(good[: len(good) // 2])
    log_before = (out / "log.csv").read_text()
    res = run_script("--resume", str(out))
    assert res.returncode == 2 and "corrupted" in res.stderr and "Traceback" not in res.stderr
    assert (out / "log.csv").read_text() == log_before  # nothing already computed is lost


def test_resume_of_a_run_begun_by_another_version(tmp_path):
    out = tmp_path / "run"
    assert run_script("--generations", "1", "--out", str(out), "--no-usd", "--quiet", *SMALL).returncode == 0
    config = json.loads((out / "config.json").read_text())
    config["versions"]["warp_animats"] = "0.0.1"
    (out / "config.json").write_text(json.dumps(config))
    log_before = (out / "log.csv").read_text()
    res = run_script("--resume", str(out))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "begun by warp_animats 0.0.1" in res.stderr and "Install warp_animats 0.0.1" in res.stderr
    assert (out / "log.csv").read_text() == log_before


def test_help_explains_every_option():
    res = run_script("--help")
    assert res.returncode == 0
    for opt in (
        "--scene",
        "--generations",
        "--subpop-size",
        "--trials",
        "--hidden",
        "--stagnation",
        "--seed",
        "--device",
        "--out",
        "--resume",
        "--episode-seconds",
        "--no-usd",
        "--quiet",
        "--evolve-muscle",
        "--step-multiple",
    ):
        assert opt in res.stdout


def test_evolved_muscles_are_saved_with_the_best_network_and_rebuilt_from_it(tmp_path):
    from warp_animats.rollout import Evaluator
    from warp_animats.run import load_best

    out = tmp_path / "frog"
    genes = ["--evolve-muscle", "stiffness", "0", "50", "--evolve-muscle", "rest_length_scale", "0.9", "1.1"]
    res = run_script("--scene", "frog", "--generations", "2", "--out", str(out), "--no-usd", "--quiet", *SMALL, *genes)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    muscles = summary["muscles"]
    assert len(muscles) == 18
    for name, values in muscles.items():
        assert set(values) == {"stiffness", "rest_length_scale"}, name
        assert 0.0 <= values["stiffness"] <= 50.0 and 0.9 <= values["rest_length_scale"] <= 1.1
    assert muscles["hip_flexor_l"] == muscles["hip_flexor_r"]  # one output drives both legs, one gene
    assert summary["best_fitness_rerun"] == pytest.approx(summary["best_fitness"], rel=1e-6)
    with np.load(out / "best.npz") as d:
        assert d["muscle_genes"].shape == (18,)  # 2 parameters x 9 outputs
    genome, shape, scene, cfg, fitness = load_best(out)
    assert cfg.muscle_genes == (("stiffness", 0.0, 50.0), ("rest_length_scale", 0.9, 1.1))
    for m in scene.muscles:  # the scene load_best returns carries the best animat's muscles
        assert m.stiffness == pytest.approx(muscles[m.name]["stiffness"])
        assert m.rest_length_scale == pytest.approx(muscles[m.name]["rest_length_scale"])
    again = Evaluator(scene, capacity=1, device="cpu").evaluate(genome[None, :], shape=shape, seed=cfg.seed)
    assert again.fitness[0] == pytest.approx(fitness, rel=1e-6)


def test_step_multiple_coarsens_the_step_and_keeps_the_control_period():
    import dataclasses

    from warp_animats.run import RunConfig, scene_for_run
    from warp_animats.scene import load_scene

    scene = load_scene("plate_fish")
    cfg = RunConfig("plate_fish", 1, 2, 2, 3, 2, 0, "cpu", 2.0, 1, usd=False, step_multiple=2)
    run = scene_for_run(scene, cfg)
    assert run.simulation.dt == 2 * scene.simulation.dt
    assert run.simulation.control_dt == scene.simulation.control_dt
    assert run.simulation.episode_seconds == 2.0
    with pytest.raises(ValueError, match="step_multiple 3 must divide scene 'plate_fish''s substeps"):
        scene_for_run(scene, dataclasses.replace(cfg, step_multiple=3))
    with pytest.raises(ValueError, match=r"RunConfig\.step_multiple must be a positive integer"):
        dataclasses.replace(cfg, step_multiple=0)


def load_script(name: str):
    """A script of scripts/ as a module (they are not part of the package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_frog_strokes_refuses_a_json_file_in_a_missing_folder_before_swimming(tmp_path, capsys):
    frog_strokes = load_script("frog_strokes")
    with pytest.raises(SystemExit):
        frog_strokes.main(["--json", str(tmp_path / "no" / "strokes.json")])
    err = capsys.readouterr().err
    assert f"--json {tmp_path / 'no' / 'strokes.json'}: folder" in err and "does not exist" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--dts", "0.00125", "0"], "--dts: every time step must be positive, got 0.0"),
        # 5 ms is too coarse for the explicit drive's 0.02 N m/rad: refused with the hinge and the bound
        (
            ["--scene", str(ROOT / "docs/experiments/scenes/plate_fish_direct_explicit.toml"), "--dts", "0.005"],
            "--dts 0.005: scene 'plate_fish_direct': hinge 'j1'",
        ),
    ],
)
def test_timestep_study_refuses_a_step_before_running_any(argv, message, capsys):
    timestep_study = load_script("timestep_study")
    with pytest.raises(SystemExit):
        timestep_study.main(argv)
    out = capsys.readouterr()
    assert message in out.err and out.out == ""  # nothing ran

