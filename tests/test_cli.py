"""The main job: scripts/run_esp.py end to end, resume after SIGKILL, and clear errors (issue: the main job)."""

import csv
import importlib.util
import itertools
import json
import math
import os
import re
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
SMALL = ["--subpop-size", "4", "--trials", "2", "--stagnation", "2", "--episode-seconds", "0.5", "--workers", "1"]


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
    # with random start headings: a resume must draw the same starts as the uninterrupted run
    gens = ["--generations", "4", "--no-usd", "--quiet", "--heading-jitter", "30", *SMALL]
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
    assert 2 <= done < 4, f"killed too late ({done} generations done)"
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


def load_reproduce():
    return load_script("reproduce")


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--scene-step", "--heading-jitter", "30"],
        [
            "--experiments",
            "frog",
            "--generations",
            "45",
            "--subpop-size",
            "30",
            "--evolve-muscle",
            "stiffness",
            "0",
            "100",
            "--docs",
            "docs/experiments/muscles-45gen",
            "--markdown",
            "",
        ],
        ["--seeds", "2", "5", "--episode-seconds", "4", "--out", "runs/some where", "--experiments", "muscle_fish"],
    ],
)
def test_the_command_a_reproduction_report_prints_resolves_to_its_settings(argv):
    # the report says which command made it; that command must make the same report (it once left out
    # --generations, --out and --docs)
    import shlex

    reproduce = load_reproduce()

    def settings_of(args):
        return reproduce.resolve_settings(reproduce.build_parser().parse_args(args))

    first = settings_of(argv)
    line = reproduce.command_line(first)
    if "--markdown" in argv:
        assert "--markdown ''" in line  # no report section: printed as given, not as the path '.'
    command = shlex.split(line)
    assert command[:2] == ["python", "scripts/reproduce.py"]
    assert settings_of(command[2:]) == first


def test_paper_scale_selects_the_papers_settings():
    # the option is for a GPU and is not run here: check what it would run. The paper (section 5): the fish for
    # 50 generations, the frog with subpopulations of 500 and 10 trials for 500 generations, 14 hidden units, at
    # the scenes' own step, into folders of their own
    import shlex

    reproduce = load_reproduce()
    settings = reproduce.resolve_settings(reproduce.build_parser().parse_args(["--paper-scale"]))
    assert settings["scale"] == "paper"
    assert settings["out"] == Path("runs/reproduce-paper")
    assert settings["docs"] == reproduce.ROOT / "docs/experiments/paper-scale"
    frog = reproduce.run_config("frog", 3, settings)
    assert (frog.generations, frog.subpop_size, frog.trials, frog.hidden) == (500, 500, 10, 14)
    assert (frog.step_multiple, frog.episode_seconds, frog.seed) == (1, 10.0, 3)
    for fish in reproduce.FISH:
        cfg = reproduce.run_config(fish, 0, settings)
        assert (cfg.generations, cfg.subpop_size, cfg.trials, cfg.hidden, cfg.step_multiple) == (50, 10, 10, 9, 1)
    command = shlex.split(reproduce.command_line(settings))
    assert "--paper-scale" in command
    assert reproduce.resolve_settings(reproduce.build_parser().parse_args(command[2:])) == settings
    # a CPU budget's run folder is never mistaken for the paper's
    cpu = reproduce.resolve_settings(reproduce.build_parser().parse_args([]))
    assert cpu["out"] != settings["out"] and cpu["docs"] != settings["docs"]


def test_reproduction_caches_are_keyed_by_the_code_version(monkeypatch):
    # baselines cached by 0.1.0 were once reused by 0.2.0 in the same folder: a cache of other physics must miss
    import warp_animats
    from warp_animats.scene import load_scene

    reproduce = load_reproduce()
    settings = reproduce.resolve_settings(reproduce.build_parser().parse_args(["--experiments", "muscle_fish"]))
    scene = load_scene("plate_fish")
    key = reproduce.baseline_key("muscle_fish", scene, settings)
    assert key["code"]["warp_animats"] == warp_animats.__version__
    monkeypatch.setattr(warp_animats, "__version__", "0.0.1")
    assert reproduce.baseline_key("muscle_fish", scene, settings) != key


def test_reproduction_runs_an_experiment_on_a_variant_scene(tmp_path):
    import shlex

    from warp_animats.scene import scene_path

    reproduce = load_reproduce()
    variant = tmp_path / "frog capped.toml"
    variant.write_text(
        scene_path("frog").read_text().replace("max_force = 0.15\n", "max_force = 0.15\ntension_limit = 1.8\n")
    )
    argv = ["--experiments", "frog", "--scene", f"frog={variant}", "--out", str(tmp_path / "runs")]
    settings = reproduce.resolve_settings(reproduce.build_parser().parse_args(argv))
    assert settings["scale"] == "custom" and settings["scenes"] == {"frog": str(variant)}
    cfg = reproduce.run_config("frog", 0, settings)
    assert cfg.scene == str(variant)
    scene = reproduce.experiment_scene("frog", settings)
    assert {m.tension_limit for m in scene.muscles} == {1.8}
    # the baselines of the variant are not those of the shipped frog
    shipped = reproduce.resolve_settings(reproduce.build_parser().parse_args(["--experiments", "frog"]))
    key = reproduce.baseline_key("frog", scene, settings)
    assert key != reproduce.baseline_key("frog", reproduce.experiment_scene("frog", shipped), shipped)
    # the report's command names the file
    command = shlex.split(reproduce.command_line(settings))
    assert reproduce.resolve_settings(reproduce.build_parser().parse_args(command[2:])) == settings


@pytest.mark.parametrize(
    "value, message",
    [
        ("salmon=x.toml", "EXPERIMENT=FILE with EXPERIMENT one of muscle_fish, direct_fish, frog"),
        ("frog", "EXPERIMENT=FILE"),
        ("frog=/no/such/file.toml", "scene file does not exist"),
        ("frog=plate_fish", "its joints differ from those of the shipped scene 'frog'"),
        ("muscle_fish=plate_fish_direct", "its muscles differ from those of the shipped scene 'plate_fish'"),
    ],
)
def test_reproduction_refuses_a_scene_that_is_not_a_variant_of_the_experiment(value, message):
    reproduce = load_reproduce()
    with pytest.raises(SystemExit, match=message):
        reproduce.resolve_settings(reproduce.build_parser().parse_args(["--scene", value]))


def test_a_report_says_when_its_runs_were_evolved_by_other_code():
    reproduce = load_reproduce()
    results = {"versions": {"warp_animats": "0.2.0"}, "runs": {"frog": [{"code": "0.2.0"}, {"code": "0.2.0"}]}}
    assert reproduce.code_version_note(results) == []
    results["runs"]["muscle_fish"] = [{"code": "0.1.0"}]
    (note, blank) = reproduce.code_version_note(results)
    assert "evolved by warp_animats 0.1.0" in note and "made by 0.2.0" in note and blank == ""


def test_a_report_names_the_code_version_that_made_it():
    reproduce = load_reproduce()
    settings = {"scale": "cpu", "device": "cpu", "workers": 2, "seeds": [0, 1], "docs": "docs/experiments"}
    results = {"command": "python scripts/reproduce.py", "versions": {"warp_animats": "9.8.7"}, "settings": settings}
    line = reproduce.report_header(results | {"finished": "2026-12-14 17:54"})
    assert line.startswith("Generated by `python scripts/reproduce.py` with warp_animats 9.8.7 (scale `cpu`")
    assert "seeds 0, 1) on 2026-12-14 17:54" in line
    assert line.endswith("`docs/experiments/results.json` of that command.")


def frog_run(seed: int, ranges: dict, *, fold_depth: float = 0.1) -> dict:
    """A frog run entry of a reproduction with the measures its verdicts read."""
    joints = {j: {"range_fraction": f} for j, f in ranges.items()}
    frog = {"joints": joints, "fold_depth": fold_depth, "alignment_per_stroke_deg": 30.0, "strokes": 5.0}
    return {"seed": seed, "measures": {"frog": frog, "swim": {"final_distance": 0.1, "start_distance": 1.0}}}


def test_the_frog_joint_range_verdict_counts_seeds_whose_every_joint_sweeps_half_its_range():
    reproduce = load_reproduce()
    wide = {"hip_l": 0.9, "knee_l": 0.8, "ankle_l": 1.0, "toe_l": 0.5}
    narrow_knee = wide | {"knee_l": 0.2}
    runs = {"frog": [frog_run(0, wide), frog_run(1, narrow_knee), frog_run(2, narrow_knee | {"hip_l": 0.1})]}
    v = reproduce.verdicts(runs, {})
    r = v["frog_joint_range"]
    # seed 0's smallest joint is the toe at exactly the bar (>= passes); seeds 1 and 2 fall short at knee and hip
    assert r["per_seed"]["0"] == {"smallest_joint": "toe_l", "range_fraction": 0.5}
    assert [r["per_seed"][s]["smallest_joint"] for s in ("1", "2")] == ["knee_l", "hip_l"]
    assert (r["seeds_meeting"], r["seeds"], r["verdict"]) == (1, 3, "partly")
    # the knee criterion of claim 2 reads the same runs: only seed 0 has a knee at half its range
    assert v["claim2"]["counts"]["large_knee_motion"] == 1
    runs["frog"][1] = frog_run(1, wide)
    assert reproduce.verdicts(runs, {})["frog_joint_range"]["verdict"] == "holds"
    runs = {"frog": [frog_run(0, narrow_knee)]}
    assert reproduce.verdicts(runs, {})["frog_joint_range"]["verdict"] == "does not hold"


def fish_run(seed: int, amplitude_deg: float, frequency_hz: float | None = 12.5) -> dict:
    """A fish run entry of a reproduction whose every oscillation amplitude is ``amplitude_deg``."""
    keys = ("body_amplitude_deg", "hinge_amplitude_mean_deg", "tail_amplitude_deg", "body_amplitude_whole_deg")
    oscillation = dict.fromkeys(keys, amplitude_deg) | {"frequency_hz": frequency_hz}
    return {"seed": seed, "measures": {"oscillation": oscillation}}


def test_the_claim1_ratios_carry_an_exact_one_sided_sign_test():
    reproduce = load_reproduce()
    # the binomial tails quoted for ten seeds: 8 of 10 above 1 is 56/1024, 10 of 10 is 1/1024
    assert reproduce.sign_test_p(8, 10) == 56 / 1024
    assert reproduce.sign_test_p(10, 10) == 1 / 1024
    assert reproduce.sign_test_p(0, 5) == 1.0
    assert math.isnan(reproduce.sign_test_p(0, 0))
    # four seeds, three with the muscle fish oscillating more; seed 9 has no direct fish and is left out
    muscle = [fish_run(s, a) for s, a in ((0, 20.0), (1, 30.0), (2, 10.0), (3, 40.0), (9, 50.0))]
    direct = [fish_run(s, 20.0 if s != 0 else 10.0) for s in range(4)]
    r = reproduce.verdicts({"muscle_fish": muscle, "direct_fish": direct}, {})["claim1"]["ratios"]["body_amplitude_deg"]
    assert (r["n"], r["above_1"]) == (4, 3)
    assert r["sign_test_p"] == 5 / 16
    assert list(r["per_seed"]) == ["0", "1", "2", "3"]
    # the rank-sum test is unpaired and reads every run: muscle 10, 20, 30, 40, 50 against direct 10, 20, 20, 20
    assert r["rank_sum_p"] == reproduce.rank_sum_p([10.0, 20.0, 30.0, 40.0, 50.0], [10.0, 20.0, 20.0, 20.0])


def test_the_rank_sum_p_value_is_the_exact_tail_over_every_ordering():
    reproduce = load_reproduce()
    rng = np.random.default_rng(3)
    for m, n in ((1, 1), (3, 4), (5, 2), (4, 6)):
        a, b = rng.normal(0.3, 1.0, m), rng.normal(0.0, 1.0, n)
        u = sum(x > y for x in a for y in b)
        # brute force: every way of choosing which ranks of the pooled sample are a's
        tail = 0
        for ranks in itertools.combinations(range(m + n), m):
            chosen = set(ranks)
            below = 0
            u_k = 0
            for r in range(m + n):
                if r in chosen:
                    u_k += below
                else:
                    below += 1
            tail += u_k >= u
        assert reproduce.rank_sum_p(a, b) == tail / math.comb(m + n, m)
    # complete separation over ten runs each: 1 / C(20, 10); reversed: every ordering has U >= 0
    assert reproduce.rank_sum_p(np.arange(10.0) + 10, np.arange(10.0)) == 1 / math.comb(20, 10)
    assert reproduce.rank_sum_p(np.arange(10.0), np.arange(10.0) + 10) == 1.0
    assert math.isnan(reproduce.rank_sum_p([], [1.0])) and math.isnan(reproduce.rank_sum_p([1.0, math.nan], [math.nan]))


def fish_report(folder, version: str, amplitudes: dict, *, generations: int = 20, wave: float = 275.0):
    """A reproduce.py --docs folder holding fish runs with the given body amplitudes per experiment and seed."""
    budget = {"generations": generations, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0}
    results = {
        "versions": {"warp_animats": version},
        "settings": {
            "scene_step": True,
            "heading_jitter_deg": 0.0,
            "muscle_genes": None,
            "device": "cpu",
            "budget": {"muscle_fish": budget, "direct_fish": budget},
        },
        "runs": {e: [fish_run(s, a) for s, a in by_seed.items()] for e, by_seed in amplitudes.items()},
        "baselines": {e: {"wave": {"best_fitness": wave}} for e in amplitudes},
    }
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(results))
    return folder


def test_pool_claim1_tests_claim1_over_the_runs_of_several_reports(tmp_path, capsys):
    pool_claim1 = load_script("pool_claim1")
    a = fish_report(tmp_path / "a", "0.2.0", {"muscle_fish": {0: 30.0, 1: 20.0}, "direct_fish": {0: 10.0, 1: 10.0}})
    b = fish_report(tmp_path / "b", "0.2.1", {"muscle_fish": {0: 5.0, 1: 40.0}, "direct_fish": {0: 10.0, 1: 20.0}})
    out = pool_claim1.pool([a, b])
    r = out["claim1"]["ratios"]["body_amplitude_deg"]
    # seed 0 of a and seed 0 of b are two run pairs: ratios 3, 2, 0.5, 2
    assert r["per_seed"] == {f"{a}#0": 3.0, f"{a}#1": 2.0, f"{b}#0": 0.5, f"{b}#1": 2.0}
    assert (r["n"], r["above_1"], r["sign_test_p"]) == (4, 3, 5 / 16)
    assert out["amplitudes"]["muscle_fish"]["body_amplitude_deg"]["mean"] == 23.75
    assert [row["version"] for row in out["reports"]] == ["0.2.0", "0.2.1"]
    # with two reports each one's runs against the other's: one two-sided p per fish and amplitude, the same both ways
    agree = out["agreement"]
    reproduce = load_reproduce()
    expected = 2 * min(reproduce.rank_sum_p([30.0, 20.0], [5.0, 40.0]), reproduce.rank_sum_p([5.0, 40.0], [30.0, 20.0]))
    assert agree[str(a)]["muscle_fish"]["body_amplitude_deg"] == agree[str(b)]["muscle_fish"]["body_amplitude_deg"]
    assert agree[str(a)]["muscle_fish"]["body_amplitude_deg"] == min(1.0, expected)
    # one report alone is its own claim-1 table, with nothing to agree with
    alone = pool_claim1.pool([a])
    assert alone["agreement"] == {} and alone["claim1"]["ratios"]["body_amplitude_deg"]["n"] == 2
    # every run's amplitudes travel with the pool (the figure draws them), keyed like the ratios
    assert out["per_run"]["direct_fish"][f"{b}#1"]["body_amplitude_deg"] == 20.0
    table, figure = tmp_path / "pool.json", tmp_path / "pool.png"
    assert pool_claim1.main([str(a), str(b), "--json", str(table), "--figure", str(figure)]) == 0
    printed = capsys.readouterr().out
    assert "3 / 4 above 1" in printed and "best open-loop wave fitness: muscle_fish 275.00" in printed
    assert json.loads(table.read_text())["command"].startswith("python scripts/pool_claim1.py")
    assert figure.read_bytes().startswith(b"\x89PNG") and f"wrote {figure}" in printed


def test_pool_claim1_splits_each_fishs_runs_by_their_beat(tmp_path, capsys):
    pool_claim1 = load_script("pool_claim1")
    a = fish_report(tmp_path / "a", "0.2.0", {"muscle_fish": {0: 30.0, 1: 20.0}, "direct_fish": {0: 10.0, 1: 30.0}})
    b = fish_report(tmp_path / "b", "0.2.1", {"muscle_fish": {0: 24.0}, "direct_fish": {0: 14.0}})
    results = json.loads((a / "results.json").read_text())
    # direct fish seed 0 of a beats at the 25-Hz limit, muscle fish seed 1 has no measured beat
    results["runs"]["direct_fish"][0]["measures"]["oscillation"]["frequency_hz"] = 25.0
    results["runs"]["muscle_fish"][1]["measures"]["oscillation"]["frequency_hz"] = None
    (a / "results.json").write_text(json.dumps(results))
    results = json.loads((b / "results.json").read_text())
    results["runs"]["direct_fish"][0]["measures"]["oscillation"]["frequency_hz"] = 20.0  # at the split: fast
    (b / "results.json").write_text(json.dumps(results))
    split = pool_claim1.pool([a, b], split_hz=20.0)["split"]
    assert split["direct_fish"]["fast"]["runs"] == {str(a): 1, str(b): 1}
    assert split["direct_fish"]["slow"]["runs"] == {str(a): 1, str(b): 0}
    assert split["direct_fish"]["fast"]["amplitudes"]["body_amplitude_deg"]["mean"] == 12.0
    assert split["direct_fish"]["slow"]["amplitudes"]["tail_amplitude_deg"]["mean"] == 30.0
    # the run without a beat is in neither group
    assert split["muscle_fish"]["slow"]["runs"] == {str(a): 1, str(b): 1}
    assert split["muscle_fish"]["fast"]["amplitudes"]["hinge_amplitude_mean_deg"]["n"] == 0
    assert "split" not in pool_claim1.pool([a, b])
    assert pool_claim1.main([str(a), str(b), "--split-frequency", "20"]) == 0
    printed = capsys.readouterr().out
    assert "at or above 20 Hz" in printed and f"direct_fish fast: {a} 1, {b} 1; body 12.0 ± 2.8" in printed
    with pytest.raises(SystemExit, match=r"--split-frequency -1\.0: give a frequency in Hz above 0"):
        pool_claim1.main([str(a), "--split-frequency", "-1"])


def test_pool_claim1_refuses_reports_it_cannot_pool_and_says_why(tmp_path):
    pool_claim1 = load_script("pool_claim1")
    fish = {"muscle_fish": {0: 30.0}, "direct_fish": {0: 10.0}}
    a = fish_report(tmp_path / "a", "0.2.1", fish)
    twin = fish_report(tmp_path / "twin", "0.2.1", fish)
    longer = fish_report(tmp_path / "longer", "0.2.0", fish, generations=50)
    only_muscle = fish_report(tmp_path / "only_muscle", "0.2.0", {"muscle_fish": {0: 30.0}})
    cases = (
        ([a, twin], "muscle_fish seed 0 is also in"),
        ([a, longer], "setting budget.muscle_fish.generations = 50 differs"),
        ([a, only_muscle], "no runs of direct_fish"),
        ([a, tmp_path / "none"], "no results.json"),
        ([a, tmp_path / "a"], "given twice"),
    )
    for folders, message in cases:
        with pytest.raises(SystemExit, match=message):
            pool_claim1.main([str(f) for f in folders])
    for option in ("--json", "--figure"):
        with pytest.raises(SystemExit, match=f"{option} .*does not exist"):
            pool_claim1.main([str(a), option, str(tmp_path / "no" / "pool.out")])


def test_a_report_counts_the_failed_evaluations_of_an_experiments_runs():
    reproduce = load_reproduce()
    runs = [{"summary": {"failed_copies": f, "evaluations": 1500}} for f in (16, 11, 0)]
    assert reproduce.failed_evaluations(runs) == "27 (0.6 %)"
    assert reproduce.failed_evaluations(runs[2:]) == "0 (0 %)"
    assert reproduce.failed_evaluations([]) == ""


def write_report(folder: Path, subpop: int, knee: list[float]) -> Path:
    """A reproduce.py --docs folder of frog runs with the given knee range fractions."""
    runs = [
        {"seed": i, "measures": {"frog": {"joints": {"knee_l": {"range_fraction": k}}}}} for i, k in enumerate(knee)
    ]
    results = {"settings": {"budget": {"frog": {"subpop_size": subpop, "generations": 15}}}, "runs": {"frog": runs}}
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(results))
    return folder


def test_compare_reports_correlates_a_measure_with_the_setting_the_reports_differ_in(tmp_path):
    compare_reports = load_script("compare_reports")
    small = write_report(tmp_path / "pop10", 10, [0.1, 0.2])
    wide = write_report(tmp_path / "pop30", 30, [0.3, 0.4, math.nan])
    out = compare_reports.compare(
        [small, wide],
        experiment="frog",
        by="subpop_size",
        measures=("frog.joints.knee_l.range_fraction",),
        permutations=20000,
        seed=0,
    )
    (row10, row30) = out["reports"]
    assert row10["measures"]["frog.joints.knee_l.range_fraction"]["mean"] == pytest.approx(0.15)
    assert row30["seeds"] == 3 and row30["measures"]["frog.joints.knee_l.range_fraction"]["mean"] == pytest.approx(0.35)
    c = out["correlation"]["frog.joints.knee_l.range_fraction"]
    # the NaN run is left out; ranks of the setting (0.5, 0.5, 2.5, 2.5) against (0, 1, 2, 3): rho = 4 / (2 sqrt 5)
    assert c["runs"] == 4 and c["rho"] == pytest.approx(2 / math.sqrt(5))
    # |rho| is that large when both of the two largest values fall in one report: 2 of the 6 splits. 0.02 is six
    # standard errors of a share of 1/3 over 20000 permutations
    assert c["p"] == pytest.approx(1 / 3, abs=0.02)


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


def test_compare_reports_writes_every_runs_value_and_a_figure(tmp_path, capsys):
    compare_reports = load_script("compare_reports")
    small = write_report(tmp_path / "pop10", 10, [0.1, 0.2])
    wide = write_report(tmp_path / "pop30", 30, [0.3, math.nan])
    argv = [str(small), str(wide), "--measure", "frog.joints.knee_l.range_fraction", "--permutations", "10"]
    figure, table = tmp_path / "cmp.png", tmp_path / "cmp.json"
    assert compare_reports.main([*argv, "--figure", str(figure), "--json", str(table)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # strict JSON: the NaN run is null, not a bare NaN that other readers refuse
    out = json.loads(table.read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    rows = [r["measures"]["frog.joints.knee_l.range_fraction"] for r in out["reports"]]
    assert [r["values"] for r in rows] == [[0.1, 0.2], [0.3, None]]
    assert rows[1]["std"] is None and out["command"].startswith("python scripts/compare_reports.py")
    # an output folder that does not exist is refused before anything is compared, naming the option
    capsys.readouterr()
    with pytest.raises(SystemExit, match=re.escape(f"--figure {tmp_path / 'no' / 'x.png'}: folder")):
        compare_reports.main([*argv, "--figure", str(tmp_path / "no" / "x.png")])
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--experiment", "muscle_fish"], "no runs of experiment 'muscle_fish' (it has: frog)"),
        (["--by", "hidden"], "--by 'hidden' is not a budget setting"),
        (["--measure", "frog.joints.ankle_l.range_fraction"], "frog.joints has no 'ankle_l' (it has: knee_l)"),
    ],
)
def test_compare_reports_names_what_it_cannot_compare(tmp_path, argv, message):
    compare_reports = load_script("compare_reports")
    folder = write_report(tmp_path / "pop10", 10, [0.1, 0.2])
    with pytest.raises(SystemExit, match=re.escape(message)):
        compare_reports.main([str(folder), *argv])
    with pytest.raises(SystemExit, match=r"no results\.json"):
        compare_reports.main([str(tmp_path / "missing")])


def test_a_reproduction_refuses_a_finished_run_made_with_other_settings(tmp_path):
    # a finished run is skipped; one with another budget in the same --out would make a report over mixed budgets
    from warp_animats.run import prepare_folder

    reproduce = load_reproduce()
    argv = ["--experiments", "frog", "--generations", "3", "--out", str(tmp_path / "runs")]
    settings = reproduce.resolve_settings(reproduce.build_parser().parse_args(argv))
    folder = tmp_path / "runs" / "frog" / "seed0"
    prepare_folder(reproduce.run_config("frog", 0, settings), folder)
    (folder / "summary.json").write_text("{}")
    assert reproduce.ensure_run(folder, reproduce.run_config("frog", 0, settings), progress=False) == ("done", 0.0)
    longer = reproduce.resolve_settings(reproduce.build_parser().parse_args([*argv, "--generations", "5"]))
    with pytest.raises(SystemExit, match=r"holds a run with other settings .*'generations': \(3, 5\)"):
        reproduce.ensure_run(folder, reproduce.run_config("frog", 0, longer), progress=False)
    # the device and the worker count do not change a result
    other_workers = reproduce.resolve_settings(reproduce.build_parser().parse_args([*argv, "--workers", "1"]))
    assert reproduce.ensure_run(folder, reproduce.run_config("frog", 0, other_workers), progress=False)[0] == "done"
