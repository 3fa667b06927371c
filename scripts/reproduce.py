#!/usr/bin/env python
"""Reproduce the claims of Furukawa et al. (section 6) with the project's run machinery.

Evolves, with the same budget and seeds, the plate fish with elastic-spring muscles (``plate_fish``), the plate fish
with directly driven joints (``plate_fish_direct``) and the frog with viscoelastic muscles (``frog``); measures the
best rollout of every run (:mod:`warp_animats.analysis`); evaluates baselines (random networks, the best open-loop
travelling wave of a small grid); writes ``results.json``, the figures and a markdown report of tables into
``--docs``, splices the report into ``EXPERIMENTS.md`` between its markers, and prints it.

Every run is a results folder ``<out>/<experiment>/seed<k>`` of :mod:`warp_animats.run`. Finished runs (with
``summary.json``) are skipped, interrupted ones (with ``checkpoint.npz``) resumed, so the command can be rerun
at any time; a folder whose run was made with other settings is refused. The baselines are cached in
``<out>/baselines``. ``python scripts/reproduce.py --help`` lists the
options.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from warp_animats.jsonsafe import json_safe

ROOT = Path(__file__).resolve().parent.parent

#: Experiment name -> (scene, label).
EXPERIMENTS = {
    "muscle_fish": ("plate_fish", "plate fish, elastic-spring muscles"),
    "direct_fish": ("plate_fish_direct", "plate fish, joints driven directly"),
    "frog": ("frog", "frog, viscoelastic muscles"),
}
FISH = ("muscle_fish", "direct_fish")

#: The CPU budget (2 cores, well under an hour for 15 runs): the fish get the paper's population and episode with 20
#: of its 50 generations; the frog gets the fish's population (10 neurons per subpopulation instead of 500) and 15
#: generations instead of 500. All at twice the scenes' physics step (1.25 instead of 0.625 ms: half the CPU time;
#: the muscle fish's distance curve then moves 1.6-3.2 % of its start distance instead of < 1 %, see
#: ``scripts/timestep_study.py``); the robustness table re-simulates every best network at 1/2 and 1/4 of it.
CPU_BUDGET = {
    "muscle_fish": {"generations": 20, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 2},
    "direct_fish": {"generations": 20, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 2},
    "frog": {"generations": 15, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 2},
}

PAPER_BUDGET = {
    "muscle_fish": {"generations": 50, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0},
    "direct_fish": {"generations": 50, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0},
    "frog": {"generations": 500, "subpop_size": 500, "trials": 10, "episode_seconds": 10.0},
}

#: Random-network baseline: this many genomes, uniform in ESP's initial range, from this seed.
RANDOM_NETWORKS = 20
RANDOM_SEED = 12345
#: Open-loop travelling wave ``s_k(t) = clip(0.5 + A sin(2 pi f t - k lag), 0, 1)``, k = command (head to tail):
#: a coarse grid, then one refinement of +-STEP around the best point.
WAVE_GRID = {
    "amplitude": (0.1, 0.2, 0.3, 0.4, 0.5),
    "frequency_hz": (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0, 12.0),
    "lag_rad": (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0),
}
WAVE_REFINE_STEP = {"amplitude": 0.05, "frequency_hz": 0.25, "lag_rad": 0.25}
#: Open-loop fold-and-kick strokes of the frog (``warp_animats.open_loop.FoldKickStroke``: the hip, knee and ankle
#: flexors pull at ``level`` for ``fold_share`` of each period, then the extensors, with or without the ankle-toe
#: muscle), every combination; periods from 2 s down to 4 control steps. The report gives the best stroke and the
#: best deep one, which sweeps at least ``STROKE_DEEP_RANGE`` of every leg joint's range (the paper's stroke).
STROKE_GRID = {
    "frequency_hz": (0.5, 1.0, 1.25, 2.0, 2.5, 5.0, 8.33, 12.5),
    "fold_share": (0.3, 0.5, 0.7),
    "level": (0.5, 1.0),
}
STROKE_DEEP_RANGE = 0.5

#: Claim 1 holds when the per-seed ratios of body oscillation, muscle / direct, have mean - std > 1.
#: Claim 2's criteria, checked per frog run (the claim holds when a majority of seeds meets all of them):
FROG_CRITERIA = {
    "fold_depth_min": 0.5,  # at some instant every leg joint is flexed to >= half its folded limit
    "alignment_per_stroke_max_deg": 15.0,  # at each stroke's extension all four joints are within 15 deg of 0
    "strokes_min": 2.0,  # a periodic stroke: >= 2 strokes in the swimming phase
    "knee_range_fraction_min": 0.5,  # a large motion: the knee sweeps >= half its movable range
}

#: Fig. 13 leaves a gap where a plate is tilted this far from upright (its heading in the horizontal plane is
#: then no measure of the undulation), deg.
TILT_GAP_DEG = 60.0

MARK_BEGIN = "<!-- BEGIN reproduce.py {scale} -->"
MARK_END = "<!-- END reproduce.py {scale} -->"


# ----------------------------------------------------------------------------------------------------------------------
# command line


def build_parser() -> argparse.ArgumentParser:
    from warp_animats.cli import add_evolve_muscle_option, jitter_degrees, positive_int

    p = argparse.ArgumentParser(
        prog="reproduce.py",
        description="Reproduce the paper's section-6 claims: evolve the muscle fish, the direct-control fish and "
        "the frog over seeds, measure the best rollouts, compare with baselines, write results, figures and tables.",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="runs folder (default: runs/reproduce, -paper with --paper-scale)"
    )
    p.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="where results.json, the figures and report.md go "
        "(default: docs/experiments, docs/experiments/paper-scale with --paper-scale)",
    )
    p.add_argument(
        "--markdown",
        type=Path,
        default=ROOT / "EXPERIMENTS.md",
        help="file whose generated section (between the markers of this scale) is replaced by the report; '' for none",
    )
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="seeds (default: 0 1 2 3 4)")
    p.add_argument(
        "--experiments",
        nargs="+",
        choices=list(EXPERIMENTS),
        default=list(EXPERIMENTS),
        help="subset of experiments (default: all)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="evaluation processes per run (default: 2 on a CPU with 2+ cores, 1 on CUDA)",
    )
    p.add_argument("--device", default=None, help="Warp device (default: cpu; with --paper-scale: Warp's default)")
    p.add_argument(
        "--paper-scale",
        action="store_true",
        help="the paper's settings (fish: 50 generations; frog: subpopulations of 500, 500 generations) for a GPU",
    )
    p.add_argument(
        "--generations",
        type=positive_int,
        default=None,
        help="override every experiment's generations (a quick check, not the reproduction; scale 'custom')",
    )
    p.add_argument(
        "--subpop-size",
        type=positive_int,
        default=None,
        help="override every experiment's neurons per subpopulation (each generation evaluates trials x this many "
        "networks; scale 'custom')",
    )
    p.add_argument("--episode-seconds", type=float, default=None, help="override the episode length (scale 'custom')")
    p.add_argument(
        "--heading-jitter",
        type=jitter_degrees,
        default=0.0,
        metavar="DEG",
        help="evolve with every evaluation's start turned by a random angle in [-DEG, DEG] (run_esp.py's option; "
        "the measures still use the fixed start); scale 'cpu-jitterDEG' with its own folders and report markers",
    )
    p.add_argument(
        "--scene-step",
        action="store_true",
        help="evolve at the scenes' own physics step instead of the CPU budget's twice-coarser one (about twice the "
        "time); scale '<scale>-scenestep' with its own folders and report markers",
    )
    add_evolve_muscle_option(
        p, where=" in the muscle-driven experiments (scale '<scale>-muscles' with its own folders and report markers)"
    )
    p.add_argument(
        "--scene",
        action="append",
        default=[],
        metavar="EXPERIMENT=FILE",
        help="run EXPERIMENT on another scene file (a variant of its shipped scene with the same joints and "
        "actuators: other muscle parameters, drive model, step; scale 'custom'); repeat for several",
    )
    p.add_argument("--progress", action="store_true", help="show each run's progress bar")
    p.add_argument("--skip-runs", action="store_true", help="do not evolve: report the finished runs only")
    return p


def resolve_settings(args) -> dict:
    import warp as wp

    from warp_animats.cli import muscle_genes_of

    wp.config.quiet = True
    budget = PAPER_BUDGET if args.paper_scale else CPU_BUDGET
    scale = "paper" if args.paper_scale else "cpu"
    budget = {k: dict(v) for k, v in budget.items()}
    if args.generations is not None or args.subpop_size is not None or args.episode_seconds is not None:
        scale = "custom"
        for v in budget.values():
            if args.generations is not None:
                v["generations"] = int(args.generations)
            if args.subpop_size is not None:
                v["subpop_size"] = int(args.subpop_size)
            if args.episode_seconds is not None:
                v["episode_seconds"] = float(args.episode_seconds)
    scenes = scene_overrides(args.scene)
    if scenes:
        scale = "custom"
    if args.scene_step:
        for v in budget.values():
            v["step_multiple"] = 1
    jitter = float(args.heading_jitter)
    device = args.device or ("cpu" if scale == "cpu" else str(wp.get_device()))
    dev = wp.get_device(device)
    workers = args.workers or (1 if dev.is_cuda else max(1, min(2, os.cpu_count() or 1)))
    default_out = {"cpu": "runs/reproduce", "paper": "runs/reproduce-paper", "custom": "runs/reproduce-custom"}[scale]
    default_docs = {"cpu": ROOT / "docs/experiments", "paper": ROOT / "docs/experiments/paper-scale"}.get(scale)
    if args.scene_step:
        default_out = f"{default_out}-scenestep"
        default_docs = None if default_docs is None else default_docs / "scenestep"
        scale = f"{scale}-scenestep"
    if jitter > 0.0:
        tag = f"jitter{jitter:g}"
        default_out = f"{default_out}-{tag}"
        default_docs = None if default_docs is None else default_docs / tag
        scale = f"{scale}-{tag}"
    try:
        genes = muscle_genes_of(args.evolve_muscle)
    except ValueError as e:
        raise SystemExit(f"reproduce.py: error: {e}") from None
    if genes is not None:
        default_out = f"{default_out}-muscles"
        default_docs = None if default_docs is None else default_docs / "muscles"
        scale = f"{scale}-muscles"
    out = args.out if args.out is not None else Path(default_out)
    if args.docs is not None:
        docs = args.docs
    else:
        docs = default_docs if default_docs is not None else out / "report"
    markdown = args.markdown if str(args.markdown) not in ("", ".") else None
    given = {  # options that change what runs or where it goes, as given, for the command a report prints
        "generations": args.generations,
        "subpop_size": args.subpop_size,
        "episode_seconds": args.episode_seconds,
        "scenes": {e: shown_path(Path(f)) for e, f in scenes.items()} or None,
        "seeds": None if list(args.seeds) == [0, 1, 2, 3, 4] else [int(s) for s in args.seeds],
        "out": None if args.out is None else shown_path(Path(args.out)),
        "docs": None if args.docs is None else shown_path(Path(args.docs)),
        "markdown": None
        if Path(args.markdown) == ROOT / "EXPERIMENTS.md"
        else ("" if str(args.markdown) in ("", ".") else shown_path(Path(args.markdown))),
    }
    return {
        "scale": scale,
        "given": given,
        "heading_jitter_deg": jitter,
        "scene_step": bool(args.scene_step),
        "muscle_genes": genes,
        "scenes": {e: str(f) for e, f in scenes.items()},
        "budget": budget,
        "device": str(dev),
        "workers": int(workers),
        "out": Path(out),
        "docs": Path(docs),
        "markdown": markdown,
        "seeds": [int(s) for s in args.seeds],
        "experiments": [e for e in EXPERIMENTS if e in args.experiments],
    }


def scene_overrides(given: list[str]) -> dict:
    """``--scene EXPERIMENT=FILE`` options as ``{experiment: Path}``, each file checked against its experiment."""
    from warp_animats.scene import SceneError, load_scene

    out = {}
    for text in given:
        experiment, sep, file = text.partition("=")
        if not sep or experiment not in EXPERIMENTS or not file:
            raise SystemExit(
                f"reproduce.py: error: --scene {text!r}: give EXPERIMENT=FILE with EXPERIMENT one of "
                f"{', '.join(EXPERIMENTS)}"
            )
        if experiment in out:
            raise SystemExit(f"reproduce.py: error: --scene: {experiment} is given twice")
        try:
            scene, shipped = load_scene(file), load_scene(EXPERIMENTS[experiment][0])
        except SceneError as e:
            raise SystemExit(f"reproduce.py: error: --scene {text}: {e}") from None
        # the measures and baselines of an experiment read its joints and actuators by name and index
        for what, of in (
            ("joints", lambda sc: [j.name for j in sc.joints]),
            ("muscles", lambda sc: [(m.name, m.kind, m.command) for m in sc.muscles]),
            ("drives", lambda sc: [(d.joint, d.command) for d in sc.drives]),
            ("controller outputs", lambda sc: list(sc.controller.outputs)),
        ):
            if of(scene) != of(shipped):
                raise SystemExit(
                    f"reproduce.py: error: --scene {text}: its {what} differ from those of the shipped scene "
                    f"'{EXPERIMENTS[experiment][0]}' ({experiment}'s measures rely on them); change parameters only"
                )
        out[experiment] = Path(file)
    return out


def scene_source(experiment: str, settings) -> str:
    """The scene an experiment runs: its shipped scene's name, or the file given with ``--scene``."""
    return settings.get("scenes", {}).get(experiment, EXPERIMENTS[experiment][0])


def shown_path(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it (results do not depend on the checkout)."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def command_line(settings) -> str:
    parts = ["python scripts/reproduce.py"]
    if settings["scale"].startswith("paper"):
        parts.append("--paper-scale")
    if settings.get("scene_step"):
        parts.append("--scene-step")
    if settings.get("heading_jitter_deg", 0.0) > 0.0:
        parts.append(f"--heading-jitter {settings['heading_jitter_deg']:g}")
    for name, low, high in settings.get("muscle_genes") or ():
        parts.append(f"--evolve-muscle {name} {low:g} {high:g}")
    if settings["experiments"] != list(EXPERIMENTS):
        parts.append("--experiments " + " ".join(settings["experiments"]))
    given = settings.get("given", {})
    if given.get("generations") is not None:
        parts.append(f"--generations {given['generations']}")
    if given.get("subpop_size") is not None:
        parts.append(f"--subpop-size {given['subpop_size']}")
    if given.get("episode_seconds") is not None:
        parts.append(f"--episode-seconds {given['episode_seconds']:g}")
    for experiment, file in (given.get("scenes") or {}).items():
        parts.append(f"--scene {shlex.quote(f'{experiment}={file}')}")
    if given.get("seeds") is not None:
        parts.append("--seeds " + " ".join(str(k) for k in given["seeds"]))
    for option in ("out", "docs", "markdown"):
        if given.get(option) is not None:
            parts.append(f"--{option} {shlex.quote(given[option])}")
    return " ".join(parts)


# ----------------------------------------------------------------------------------------------------------------------
# runs


def run_config(experiment: str, seed: int, settings):
    from warp_animats.run import RunConfig
    from warp_animats.scene import load_scene

    scene_name = scene_source(experiment, settings)
    scene = load_scene(scene_name)
    b = settings["budget"][experiment]
    return RunConfig(
        scene=scene_name,
        generations=b["generations"],
        subpop_size=b["subpop_size"],
        trials=b["trials"],
        hidden=scene.controller.hidden,
        stagnation=scene.evolution.stagnation,
        seed=int(seed),
        device=settings["device"],
        episode_seconds=b["episode_seconds"],
        workers=settings["workers"],
        usd=False,
        heading_jitter_deg=settings.get("heading_jitter_deg", 0.0),
        step_multiple=int(b.get("step_multiple", 1)),
        # muscle parameters evolve where there are muscles (the direct fish has none)
        muscle_genes=settings.get("muscle_genes") if scene.muscles else None,
    )


#: Settings a resumed run may differ in (they do not change its result).
_FREE_FIELDS = ("device", "workers", "usd")


def check_run_settings(folder: Path, cfg) -> None:
    """Refuses a run folder whose run was made with other settings than ``cfg`` (finished or not): its result is
    not this command's, and a report over it would mix budgets."""
    from warp_animats.run import read_config

    old = read_config(folder).to_dict()
    new = cfg.to_dict()
    diff = {k: (old.get(k), new[k]) for k in new if k not in _FREE_FIELDS and old.get(k) != new[k]}
    if diff:
        raise SystemExit(
            f"reproduce.py: error: {folder} holds a run with other settings (as run, as asked): {diff}: use another "
            "--out, or the options that made it"
        )


def ensure_run(folder: Path, cfg, *, progress: bool) -> tuple[str, float]:
    """Runs, resumes or skips the run in ``folder``; returns what was done and the seconds it took."""
    from warp_animats.run import Run, RunError, prepare_folder

    begun = (folder / "config.json").is_file()
    if begun:
        check_run_settings(folder, cfg)
    if (folder / "summary.json").is_file():
        return "done", 0.0
    t0 = time.perf_counter()
    if begun:
        action = "resumed" if (folder / "checkpoint.npz").is_file() else "restarted"
    else:
        prepare_folder(cfg, folder)
        action = "ran"
    try:
        run = Run(folder, progress=progress)
    except RunError as e:
        raise SystemExit(f"reproduce.py: error: {e}") from None
    run.evolve()
    run.finish(usd=False)
    return action, time.perf_counter() - t0


def run_all(settings, *, progress: bool) -> None:
    total = len(settings["experiments"]) * len(settings["seeds"])
    k = 0
    for experiment in settings["experiments"]:
        for seed in settings["seeds"]:
            k += 1
            folder = settings["out"] / experiment / f"seed{seed}"
            cfg = run_config(experiment, seed, settings)
            print(f"[{k}/{total}] {experiment} seed {seed}: {folder} ...", flush=True)
            action, seconds = ensure_run(folder, cfg, progress=progress)
            summary = json.loads((folder / "summary.json").read_text())
            print(
                f"[{k}/{total}] {experiment} seed {seed}: {action} in {seconds:.0f} s; best fitness "
                f"{summary['best_fitness']:.2f}, final distance {100 * summary['final_distance_fraction']:.0f} % "
                "of the start",
                flush=True,
            )


# ----------------------------------------------------------------------------------------------------------------------
# measures of the runs


def experiment_scene(experiment: str, settings):
    """The scene as the experiment's runs simulate it (episode length and physics step of the budget)."""
    from warp_animats.run import scene_with_episode, scene_with_step_multiplied
    from warp_animats.scene import load_scene

    b = settings["budget"][experiment]
    scene = scene_with_episode(load_scene(scene_source(experiment, settings)), b["episode_seconds"])
    return scene_with_step_multiplied(scene, int(b.get("step_multiple", 1)))


def measures_of(experiment: str, geometry, recording, index: int = 0) -> dict:
    from warp_animats import analysis

    out = {"swim": analysis.swim_measures(geometry, recording, index=index)}
    if experiment in FISH:
        out["oscillation"] = analysis.oscillation_measures(geometry, recording, index=index)
    else:
        out["frog"] = analysis.frog_measures(geometry, recording, index=index)
    return out


def read_log(folder: Path) -> list[dict]:
    with open(folder / "log.csv", newline="") as f:
        return [{k: float(v) if k != "size_change" else v for k, v in r.items()} for r in csv.DictReader(f)]


def experiment_geometries(settings) -> dict:
    """The animat's geometry per experiment (as run: the scene with the budget's episode length)."""
    from warp_animats.animat import Animat

    return {e: Animat(experiment_scene(e, settings), device="cpu").geometry() for e in settings["experiments"]}


def analyse_runs(settings, geometries: dict) -> dict:
    from warp_animats import analysis
    from warp_animats.animat import Animat
    from warp_animats.recording import Recording
    from warp_animats.run import load_run_scene, read_config
    from warp_animats.scene import scene_path

    runs = {}
    for experiment in settings["experiments"]:
        runs[experiment] = []
        for seed in settings["seeds"]:
            folder = settings["out"] / experiment / f"seed{seed}"
            if not (folder / "summary.json").is_file():
                print(f"note: {folder} is not finished; left out of the report", file=sys.stderr)
                continue
            check_run_settings(folder, run_config(experiment, seed, settings))
            summary = json.loads((folder / "summary.json").read_text())
            rec = Recording.load(folder / "best_rollout.npz")
            geometry = geometries[experiment]
            if (folder / "scene.toml").read_text() != scene_path(scene_source(experiment, settings)).read_text():
                # the scene file changed since this run: measure it on the scene it was run on
                geometry = Animat(load_run_scene(folder, read_config(folder)), device="cpu").geometry()
            log = read_log(folder)
            measures = measures_of(experiment, geometry, rec)
            if experiment not in FISH:  # the viscoelastic muscles' tension against eq. 10's u = U s
                u_max = np.array([m.max_force for m in load_run_scene(folder, read_config(folder)).muscles])
                measures["muscle"] = analysis.muscle_tension_measures(geometry, rec, u_max)
            runs[experiment].append(
                {
                    "seed": seed,
                    "folder": str(folder),
                    "code": json.loads((folder / "config.json").read_text()).get("versions", {}).get("warp_animats"),
                    "summary": summary,
                    "measures": measures,
                    "curve": {
                        "generation": [r["generation"] for r in log],
                        "evaluations": [r["evaluations"] for r in log],
                        "best_so_far": [r["best_so_far"] for r in log],
                        "mean": [r["mean"] for r in log],
                    },
                }
            )
    return runs


# ----------------------------------------------------------------------------------------------------------------------
# baselines


def random_baseline(scene, settings) -> tuple[dict, object]:
    """``RANDOM_NETWORKS`` random networks (uniform in ESP's initial range): their results and recording."""
    from warp_animats.esp import ESPConfig
    from warp_animats.rollout import Evaluator

    init_range = ESPConfig.__dataclass_fields__["init_range"].default
    ev = Evaluator(scene, capacity=RANDOM_NETWORKS, device=settings["device"])
    rng = np.random.default_rng(RANDOM_SEED)
    genomes = rng.uniform(-init_range, init_range, size=(RANDOM_NETWORKS, ev.shape.genome_size))
    res = ev.evaluate(genomes, record=list(range(RANDOM_NETWORKS)))
    info = {
        "networks": RANDOM_NETWORKS,
        "seed": RANDOM_SEED,
        "init_range": init_range,
        "failed": int(res.failed_count),
        "failed_mask": [bool(v) for v in res.failed],
        "fitness": [float(v) for v in res.fitness],
    }
    return info, res.recording


def wave_baseline(scene, settings) -> tuple[dict, object]:
    """The best open-loop travelling wave of a coarse grid and one refinement: its results and recording."""
    from warp_animats.open_loop import wave_commands
    from warp_animats.rollout import Evaluator

    n_out = scene.n_outputs
    coarse = np.array(list(itertools.product(*WAVE_GRID.values())), dtype=np.float64)
    ev = Evaluator(scene, capacity=len(coarse), device=settings["device"])
    res = ev.evaluate_open_loop(wave_commands(coarse, n_out), count=len(coarse))
    best = coarse[int(np.argmin(res.fitness))]
    steps = np.array(list(WAVE_REFINE_STEP.values()))
    fine = np.array(list(itertools.product(*[(b - s, b, b + s) for b, s in zip(best, steps)])), dtype=np.float64)
    fine[:, 0] = np.clip(fine[:, 0], 0.02, 0.5)
    fine[:, 1] = np.maximum(fine[:, 1], 0.1)
    fine = np.unique(fine, axis=0)
    res_fine = ev.evaluate_open_loop(wave_commands(fine, n_out), count=len(fine))
    points = np.concatenate([coarse, fine])
    fitness = np.concatenate([res.fitness, res_fine.fitness])
    final = np.concatenate([res.final_distance, res_fine.final_distance])
    i = int(np.argmin(fitness))
    ev1 = Evaluator(scene, capacity=1, device=settings["device"])
    rec = ev1.evaluate_open_loop(wave_commands(points[i : i + 1], n_out), count=1, record=[0]).recording
    start = float(rec.distance[0, 0])
    per_frequency = []
    for f in WAVE_GRID["frequency_hz"]:
        sel = np.flatnonzero(coarse[:, 1] == f)
        k = sel[int(np.argmin(res.fitness[sel]))]
        per_frequency.append(
            {
                "frequency_hz": f,
                "amplitude": coarse[k, 0],
                "lag_rad": coarse[k, 2],
                "fitness": float(res.fitness[k]),
                "final_fraction": float(res.final_distance[k] / start),
            }
        )
    info = {
        "grid": {k: list(v) for k, v in WAVE_GRID.items()},
        "refine_step": WAVE_REFINE_STEP,
        "evaluated": len(points),
        "forward_fraction": float(np.mean(final < start)),
        "best": {"amplitude": points[i, 0], "frequency_hz": points[i, 1], "lag_rad": points[i, 2]},
        "best_fitness": float(fitness[i]),
        "per_frequency": per_frequency,
    }
    return info, rec


def stroke_baseline(scene, settings) -> tuple[dict, dict]:
    """The frog's open-loop fold-and-kick strokes of ``STROKE_GRID``: every stroke's figures, and the recordings of
    the best stroke (``stroke``) and of the best deep one (``stroke_deep``; absent if none is deep)."""
    from warp_animats.open_loop import FoldKickStroke, evaluate_fold_kick, fold_kick_commands, fold_kick_grid
    from warp_animats.rollout import Evaluator

    grid = fold_kick_grid(*STROKE_GRID.values())
    strokes = evaluate_fold_kick(scene, grid, device=settings["device"])
    ok = [r for r in strokes if not r["failed"]]
    deep = [r for r in ok if r["range_fraction_min"] >= STROKE_DEEP_RANGE]
    chosen = {}
    for name, pool in (("stroke", ok), ("stroke_deep", deep)):
        if pool:
            chosen[name] = min(pool, key=lambda r: r["fitness"])
    ev1 = Evaluator(scene, capacity=1, device=settings["device"])
    recordings = {}
    fields = ("frequency_hz", "fold_share", "level", "ankle_toe_kicks")
    for name, r in chosen.items():
        k = FoldKickStroke(*(r[f] for f in fields))
        recordings[name] = ev1.evaluate_open_loop(fold_kick_commands(scene, [k]), count=1, record=[0]).recording
    info = {
        "grid": {k: list(v) for k, v in STROKE_GRID.items()} | {"ankle_toe_kicks": [False, True]},
        "deep_range": STROKE_DEEP_RANGE,
        "evaluated": len(grid),
        "failed": len(grid) - len(ok),
        "deep_count": len(deep),
        "forward_fraction": float(np.mean([r["final_fraction"] < 1.0 for r in ok])) if ok else math.nan,
        "strokes": strokes,
    } | {name: {f: r[f] for f in fields} for name, r in chosen.items()}
    return info, recordings


def code_versions() -> dict:
    """The versions of the code that simulates: part of every cache key, so that a cache written by other physics
    is recomputed rather than reused."""
    import warp as wp

    import warp_animats

    return {"warp_animats": warp_animats.__version__, "warp": wp.__version__}


def baseline_key(experiment: str, scene, settings) -> dict:
    """What the baselines of ``experiment`` depend on; a cached entry with another key is recomputed."""
    key = {
        "format": 3,  # 3: the second-order time step (explicit hinge springs, SHAKE lever arms)
        "code": code_versions(),
        "scene": scene.name,
        # every parameter, so that a variant file (--scene) or an edited scene misses; not where the file lies
        "scene_sha256": hashlib.sha256(repr(dataclasses.replace(scene, path="")).encode()).hexdigest(),
        "episode_seconds": scene.simulation.episode_seconds,
        "dt": scene.simulation.dt,
        "substeps": scene.simulation.substeps,
        "device": settings["device"],
        "random": [RANDOM_NETWORKS, RANDOM_SEED],
        "wave": [WAVE_GRID, WAVE_REFINE_STEP] if experiment in FISH else None,
    }
    if experiment == "frog":
        key["stroke"] = [STROKE_GRID, STROKE_DEEP_RANGE]
    return json.loads(json.dumps(key))


def baselines(settings, geometries: dict) -> dict:
    """Baselines per experiment with their measures.

    The rollouts are cached in ``<out>/baselines`` (``<experiment>.json`` with the results and settings, the
    recordings as ``.npz``); the measures are computed from the recordings on every call.
    """
    from warp_animats.recording import Recording

    folder = settings["out"] / "baselines"
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for experiment in settings["experiments"]:
        scene = experiment_scene(experiment, settings)
        key = baseline_key(experiment, scene, settings)
        path = folder / f"{experiment}.json"
        files = {k: folder / f"{experiment}_{k}.npz" for k in ("random", "wave", "stroke", "stroke_deep")}
        cached = json.loads(path.read_text()) if path.is_file() else None
        # entries written before the stroke baseline do not list their recordings
        wanted = ("random", "wave") if experiment in FISH else ("random",)
        wanted = cached.get("recordings", wanted) if cached is not None else wanted
        if cached is not None and cached.get("key") == key and all(files[k].is_file() for k in wanted):
            entry = cached
            recordings = {k: Recording.load(files[k]) for k in wanted}
        else:
            t0 = time.perf_counter()
            print(f"baselines of {experiment} ...", flush=True)
            entry, recordings = {"key": key}, {}
            entry["random"], recordings["random"] = random_baseline(scene, settings)
            if experiment in FISH:
                entry["wave"], recordings["wave"] = wave_baseline(scene, settings)
            if experiment == "frog":
                entry["stroke"], strokes = stroke_baseline(scene, settings)
                recordings |= strokes
            for k, rec in recordings.items():
                rec.save(files[k])
            entry["recordings"] = sorted(recordings)
            entry["seconds"] = time.perf_counter() - t0
            path.write_text(json.dumps(json_safe(entry), indent=1))
            print(f"baselines of {experiment}: {entry['seconds']:.0f} s", flush=True)
        geometry = geometries[experiment]
        rnd = recordings["random"]
        entry["random"]["measures"] = [
            measures_of(experiment, geometry, rnd, i)
            for i in range(entry["random"]["networks"])
            if not entry["random"]["failed_mask"][i]
        ]
        if experiment in FISH:
            entry["wave"]["measures"] = measures_of(experiment, geometry, recordings["wave"])
        if experiment == "frog":
            entry["stroke"]["measures"] = {
                k: measures_of(experiment, geometry, recordings[k])
                for k in ("stroke", "stroke_deep")
                if k in recordings
            }
        out[experiment] = entry
    return out


# ----------------------------------------------------------------------------------------------------------------------
# diagnostics of the frog's knee

#: Knee angles (deg) at which the moment arms of the knee muscles are reported.
ARM_ANGLES_DEG = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0)
#: (muscle, joint) pairs of the left leg whose moment arms are reported.
ARM_PAIRS = (
    ("knee_flexor_l", "knee_l"),
    ("knee_extensor_l", "knee_l"),
    ("hip_knee_biarticular_l", "knee_l"),
    ("ankle_flexor_l", "ankle_l"),
    ("ankle_extensor_l", "ankle_l"),
)


def knee_diagnostics(settings) -> dict:
    """Can the frog's muscles unfold a folded knee? Moment arms from the scene, and an open-loop check.

    The check (2 s, three copies): for 1 s the hip, knee and ankle flexors fold the leg; then one muscle acts
    alone (none, the knee extensor, or the hip-knee biarticular muscle) for 1 s. Reported: the left knee angle at
    the end of the fold and at the end.
    """
    from warp_animats.muscles import moment_arm
    from warp_animats.rollout import Evaluator
    from warp_animats.run import scene_with_episode

    scene = experiment_scene("frog", settings)
    arms, crossing = {}, {}
    for m, j in ARM_PAIRS:
        key = f"{m} about {j}"
        arms[key] = {str(a): moment_arm(scene, m, j, a) for a in ARM_ANGLES_DEG}
        upper = next(x.limits_deg[1] for x in scene.joints if x.name == j)
        grid = np.arange(0.0, upper + 1e-9, 0.5)
        values = np.array([moment_arm(scene, m, j, a) for a in grid])
        flips = np.flatnonzero(np.sign(values[1:]) != np.sign(values[:-1]))
        crossing[key] = float(grid[flips[0] + 1]) if flips.size else None
    outputs = list(scene.controller.outputs)
    fold = [outputs.index(n) for n in ("hip flexor", "knee flexor", "ankle flexor")]
    alone = [None, outputs.index("knee extensor"), outputs.index("hip-knee biarticular")]
    check_scene = scene_with_episode(scene, 2.0)
    ev = Evaluator(check_scene, capacity=len(alone), device=settings["device"])

    def commands(t):
        c = np.zeros((len(alone), len(outputs)))
        if t < 1.0:
            c[:, fold] = 1.0
        else:
            for i, k in enumerate(alone):
                if k is not None:
                    c[i, k] = 1.0
        return c

    rec = ev.evaluate_open_loop(commands, count=len(alone), record=list(range(len(alone)))).recording
    knee = scene.joint_index("knee_l")
    at_fold = int(np.searchsorted(rec.time, 1.0 - 1e-9))
    names = ["nothing", "knee extensor", "hip-knee biarticular"]
    check = {
        n: {
            "knee_after_fold_deg": float(np.degrees(rec.hinge_q[at_fold, i, knee])),
            "knee_after_1s_alone_deg": float(np.degrees(rec.hinge_q[-1, i, knee])),
        }
        for i, n in enumerate(names)
    }
    return {"moment_arm_m": arms, "sign_change_deg": crossing, "open_loop": check}


# ----------------------------------------------------------------------------------------------------------------------
# statistics and verdicts


def stats(values) -> dict:
    """Mean, sample standard deviation (ddof 1), min, max and count of the finite ``values``."""
    v = np.array([np.nan if x is None else x for x in values], dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"mean": math.nan, "std": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    return {
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
        "n": int(v.size),
    }


#: The oscillation amplitudes whose ratio, muscle fish / direct fish, claim 1 reads, with their table labels.
CLAIM1_AMPLITUDES = (
    ("body_amplitude_deg", "body oscillation (mean plate angle)"),
    ("tail_amplitude_deg", "tail plate angle"),
    ("hinge_amplitude_mean_deg", "mean hinge angle"),
    ("body_amplitude_whole_deg", "body oscillation, whole steady window"),
)


def sign_test_p(above: int, n: int) -> float:
    """One-sided sign test: the chance of ``above`` or more of ``n`` seeds above 1 were each as likely below.

    The exact binomial tail P(X >= above) for X ~ Binomial(n, 1/2); it assumes nothing of the ratios' spread, which
    over these chaotic swims is wide and skewed (a few seeds carry the mean).
    """
    if n <= 0:
        return math.nan
    return sum(math.comb(n, i) for i in range(above, n + 1)) / 2.0**n


def rank_sum_p(a, b) -> float:
    """One-sided exact Mann-Whitney test: the chance that ``a`` ranks this far above ``b`` were both one population.

    ``U`` counts the pairs (a_i, b_j) with a_i > b_j (a tie counts half); the p-value is P(U >= U observed) over
    all C(m + n, m) equally likely orderings, counted exactly (the null distribution assumes no ties, which the
    float amplitudes make rare). Unlike the sign test it does not pair seed k of one fish with seed k of the other,
    which share nothing but the number.
    """
    a = [float(x) for x in a if x is not None and math.isfinite(x)]
    b = [float(x) for x in b if x is not None and math.isfinite(x)]
    m, n = len(a), len(b)
    if m == 0 or n == 0:
        return math.nan
    u = sum((x > y) + 0.5 * (x == y) for x in a for y in b)
    # counts[j][k]: orderings of i values of a and j of b with U = k, built up one a at a time; the largest of
    # i a's and j b's is either an a (above all j b's: U += j) or a b (U unchanged)
    counts = [[1] for _ in range(n + 1)]
    for _i in range(1, m + 1):
        row = [[1]]
        for j in range(1, n + 1):
            ways = [0] * j + counts[j]  # an a on top: i - 1 a's and j b's below it, U shifted by j
            for k, c in enumerate(row[j - 1]):  # a b on top: i a's and j - 1 b's below it
                ways[k] += c
            row.append(ways)
        counts = row
    dist = counts[n]
    return sum(c for k, c in enumerate(dist) if k >= u - 1e-9) / math.comb(m + n, m)


SWIM_KEYS = (
    "fitness",
    "mean_distance",
    "final_fraction",
    "mean_speed",
    "progress_along_line",
    "min_distance",
    "saturated_commands",
)
OSC_KEYS = (
    "body_amplitude_deg",
    "tail_amplitude_deg",
    "hinge_amplitude_mean_deg",
    "frequency_hz",
    "heading_drift_deg_per_s",
    "swim_window_s",
    "tilt_max_deg",
    "tilt_mean_deg",
    "body_amplitude_whole_deg",
    "hinge_amplitude_whole_mean_deg",
)
FROG_KEYS = (
    "range_fraction_mean",
    "range_fraction_min",
    "approach_speed",
    "stroke_frequency_hz",
    "strokes",
    "distance_per_stroke",
    "window_progress",
    "fold_time_fraction",
    "extend_time_fraction",
    "hold_time_fraction",
    "fold_share_of_motion",
    "hip_lead_knee_deg",
    "alignment_deg",
    "alignment_per_stroke_deg",
    "aligned_time_fraction",
    "fold_depth",
)


def aggregate(measures: list[dict], experiment: str) -> dict:
    """Statistics over a list of per-run (or per-network) measures."""
    agg = {"swim": {k: stats([m["swim"][k] for m in measures]) for k in SWIM_KEYS}}
    agg["swim"]["success_count"] = int(sum(m["swim"]["success"] for m in measures))
    if experiment in FISH:
        agg["oscillation"] = {k: stats([m["oscillation"][k] for m in measures]) for k in OSC_KEYS}
        for key in ("plate_amplitude_deg", "hinge_amplitude_deg"):
            arr = np.array([m["oscillation"][key] for m in measures], dtype=np.float64)
            agg["oscillation"][key] = [stats(arr[:, j]) for j in range(arr.shape[1])] if arr.size else []
    else:
        agg["frog"] = {k: stats([m["frog"][k] for m in measures]) for k in FROG_KEYS}
        joints = measures[0]["frog"]["joints"] if measures else {}
        agg["frog"]["joints"] = {
            j: {
                k: stats([m["frog"]["joints"][j][k] for m in measures])
                for k in ("range_fraction", "fold_fraction", "min_deg", "max_deg")
            }
            for j in joints
        }
    return agg


def frog_checks(m: dict) -> dict:
    f = m["frog"]
    c = FROG_CRITERIA
    checks = {
        "folds": f["fold_depth"] >= c["fold_depth_min"],
        "aligns": math.isfinite(f["alignment_per_stroke_deg"])
        and f["alignment_per_stroke_deg"] <= c["alignment_per_stroke_max_deg"],
        "strokes": math.isfinite(f["strokes"]) and f["strokes"] >= c["strokes_min"],
        "large_knee_motion": f["joints"]["knee_l"]["range_fraction"] >= c["knee_range_fraction_min"],
        "toward_light": m["swim"]["final_distance"] < m["swim"]["start_distance"],
    }
    checks["all"] = all(checks.values())
    return checks


def verdicts(runs: dict, base: dict) -> dict:
    out = {}
    if all(e in runs and runs[e] for e in FISH):
        by_seed = {e: {r["seed"]: r["measures"]["oscillation"] for r in runs[e]} for e in FISH}
        seeds = sorted(set(by_seed["muscle_fish"]) & set(by_seed["direct_fish"]))
        ratios = {}
        for key, _ in CLAIM1_AMPLITUDES:
            per = [by_seed["muscle_fish"][s][key] / by_seed["direct_fish"][s][key] for s in seeds]
            st = stats(per)
            st["per_seed"] = dict(zip([str(s) for s in seeds], per))
            st["above_1"] = int(sum(p > 1.0 for p in per))
            st["sign_test_p"] = sign_test_p(st["above_1"], len(per))
            st["rank_sum_p"] = rank_sum_p(
                [r[key] for r in by_seed["muscle_fish"].values()], [r[key] for r in by_seed["direct_fish"].values()]
            )
            st["geometric_mean"] = float(np.exp(np.mean(np.log(per)))) if per else math.nan
            ratios[key] = st
        r = ratios["body_amplitude_deg"]
        if r["n"] >= 2 and r["mean"] - r["std"] > 1.0:
            verdict = "holds"
        elif r["n"] >= 2 and r["mean"] + r["std"] < 1.0:
            verdict = "reversed"
        else:
            verdict = "inconclusive"
        out["claim1"] = {
            "statement": "the muscle fish oscillates more than the direct-control fish",
            "criterion": "per-seed ratio of body oscillation (mean plate-angle amplitude), muscle / direct: "
            "mean - std > 1 holds, mean + std < 1 reversed, otherwise inconclusive",
            "ratios": ratios,
            "verdict": verdict,
        }
    for e in FISH:
        if e not in runs or not runs[e] or e not in base:
            continue
        fit = [fixed_start_fitness(r) for r in runs[e]]
        rnd = [v for v in base[e]["random"]["fitness"] if v is not None and math.isfinite(v)]
        wave = base[e]["wave"]["best_fitness"]
        out[f"{e}_vs_baselines"] = {
            "seeds_better_than_random_mean": int(sum(f < np.mean(rnd) for f in fit)),
            "seeds_better_than_best_random": int(sum(f < np.min(rnd) for f in fit)),
            "seeds_better_than_wave": int(sum(f < wave for f in fit)),
            "seeds": len(fit),
        }
    if runs.get("frog") and "frog" in base:
        fit = [fixed_start_fitness(r) for r in runs["frog"]]
        speed = [r["measures"]["frog"]["approach_speed"] for r in runs["frog"]]
        rnd = [v for v in base["frog"]["random"]["fitness"] if v is not None and math.isfinite(v)]
        v = {
            "seeds_better_than_random_mean": int(sum(f < np.mean(rnd) for f in fit)),
            "seeds_better_than_best_random": int(sum(f < np.min(rnd) for f in fit)),
            "seeds": len(fit),
        }
        for name, m in base["frog"].get("stroke", {}).get("measures", {}).items():
            v[f"seeds_better_than_{name}"] = int(sum(f < m["swim"]["fitness"] for f in fit))
            v[f"seeds_faster_than_{name}"] = int(sum(x > m["frog"]["approach_speed"] for x in speed))
        out["frog_vs_baselines"] = v
    if runs.get("frog"):
        checks = {str(r["seed"]): frog_checks(r["measures"]) for r in runs["frog"]}
        n_all = sum(c["all"] for c in checks.values())
        counts = {k: int(sum(c[k] for c in checks.values())) for k in next(iter(checks.values()))}
        out["claim2"] = {
            "statement": "the frog folds its legs close to the body, then kicks until thigh, shin, foot and fin "
            "are aligned",
            "criteria": FROG_CRITERIA | {"toward_light": "final distance < start distance"},
            "per_seed": checks,
            "counts": counts,
            "seeds": len(checks),
            "verdict": majority_verdict(n_all, len(checks)),
        }
        out["frog_joint_range"] = frog_joint_range_verdict(runs["frog"])
    return out


def frog_joint_range_verdict(frog_runs: list) -> dict:
    """Issue 9's "the frog's best stroke uses most of each joint's range", per seed: the smallest of the leg joints'
    range fractions over the swimming phase against ``STROKE_DEEP_RANGE`` (the open-loop deep strokes' bar)."""
    per_seed = {}
    for r in frog_runs:
        joints = r["measures"]["frog"]["joints"]
        smallest = min(joints, key=lambda j: joints[j]["range_fraction"])
        per_seed[str(r["seed"])] = {"smallest_joint": smallest, "range_fraction": joints[smallest]["range_fraction"]}
    meeting = int(sum(v["range_fraction"] >= STROKE_DEEP_RANGE for v in per_seed.values()))
    n = len(per_seed)
    return {
        "statement": "the frog's best stroke uses most of each joint's range",
        "criterion": f"every leg joint sweeps at least {STROKE_DEEP_RANGE} of its limit range in the swimming phase",
        "per_seed": per_seed,
        "seeds_meeting": meeting,
        "seeds": n,
        "verdict": majority_verdict(meeting, n),
    }


def majority_verdict(meeting: int, seeds: int) -> str:
    """A frog claim holds when a majority of seeds meets it, partly when some do."""
    return "holds" if meeting > seeds / 2 else ("partly" if meeting > 0 else "does not hold")


# ----------------------------------------------------------------------------------------------------------------------
# figures


def _figure(width, height):
    from warp_animats.figures import new_figure

    return new_figure(width, height)


def fixed_start_fitness(run) -> float:
    """The best network's fitness from the scene's fixed start (its recorded rollout). Without heading jitter it is
    ESP's best fitness; with jitter ESP's best is the luckiest episode at a random start, not comparable."""
    s = run["summary"]
    return float(s.get("best_fitness_rerun", s["best_fitness"]))


def best_run(runs_of_experiment):
    return min(runs_of_experiment, key=fixed_start_fitness)


def _mark_arrival(ax, rec) -> None:
    """A dashed line where the swimming phase ends (the first sample within the arrival fraction of the light)."""
    from warp_animats import analysis

    d = rec.distance[:, 0]
    arrived = np.flatnonzero(d <= analysis.ARRIVAL_FRACTION * d[0])
    if arrived.size:
        ax.axvline(
            rec.time[arrived[0]],
            color="black",
            linestyle="--",
            linewidth=1.0,
            label=f"within {analysis.ARRIVAL_FRACTION:g} of the start distance: swimming phase ends",
        )


#: The zoomed row of Fig. 13 shows this slice of the swimming phase, s.
ZOOM_SECONDS = (1.0, 2.0)


def figure_plate_angles(path, runs, geometries):
    from warp_animats import analysis
    from warp_animats.recording import Recording

    fig = _figure(15, 9.5)
    axes = fig.subplots(2, 2, sharey="row", gridspec_kw={"height_ratios": [3, 2]})
    colors = ("#e08a33", "#d9be4c", "#8cb35a", "#6699bf", "#a680bf", "#cc7373")
    for col, e in enumerate(FISH):
        r = best_run(runs[e])
        geometry = geometries[e]
        rec = Recording.load(Path(r["folder"]) / "best_rollout.npz")
        psi = np.degrees(analysis.plate_angles(geometry, rec))
        psi[np.degrees(analysis.tilt_of_bodies(rec.body_q[:, 0])) > TILT_GAP_DEG] = np.nan  # no heading to draw
        zoom = (rec.time >= ZOOM_SECONDS[0]) & (rec.time <= ZOOM_SECONDS[1])
        for ax, sel in ((axes[0, col], slice(None)), (axes[1, col], zoom)):
            for b, body in enumerate(geometry.bodies):
                ax.plot(rec.time[sel], psi[sel, b], color=colors[b % len(colors)], linewidth=1.2, label=body.name)
            ax.axhline(0.0, color="black", linewidth=0.8)
            ax.set_xlabel("time (s)")
            ax.grid(alpha=0.3)
        top = axes[0, col]
        top.axvspan(rec.time[0], rec.time[0] + analysis.TRANSIENT_SECONDS, color="0.9", label="transient (left out)")
        _mark_arrival(top, rec)
        top.axvspan(*ZOOM_SECONDS, color="tab:blue", alpha=0.08, label="zoomed below")
        osc = r["measures"]["oscillation"]
        top.set_title(
            f"{EXPERIMENTS[e][1]}\n(seed {r['seed']}, the best of {len(runs[e])}; final distance "
            f"{100 * r['measures']['swim']['final_fraction']:.0f} % of the start)\n"
            f"body oscillation {osc['body_amplitude_deg']:.1f}°, tail {osc['tail_amplitude_deg']:.1f}°, "
            f"{osc['frequency_hz']:.1f} Hz; tilt up to {osc['tilt_max_deg']:.0f}° while swimming",
            fontsize="medium",
        )
        axes[1, col].set_title(f"zoom: {ZOOM_SECONDS[0]:g} to {ZOOM_SECONDS[1]:g} s", fontsize="medium")
    for row in range(2):
        axes[row, 0].set_ylabel("plate angle from the start-light line (deg)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize="small")
    fig.suptitle(
        "Fig. 13 counterpart: six plates' angles measured from the start-light line\n"
        f"(gaps: a plate tilted more than {TILT_GAP_DEG:g}° from upright has no heading to draw)"
    )
    fig.savefig(path)


def deepest_run(runs_of_experiment):
    """The frog run whose best network folds all leg joints furthest at once (largest fold depth)."""
    return max(runs_of_experiment, key=lambda r: r["measures"]["frog"]["fold_depth"])


def figure_frog_joints(path, runs, geometries, *, run=None, label="best frog"):
    """Fig. 16 counterpart for ``run`` (default: the best frog run)."""
    from warp_animats import analysis
    from warp_animats.recording import Recording

    r = best_run(runs["frog"]) if run is None else run
    geometry = geometries["frog"]
    rec = Recording.load(Path(r["folder"]) / "best_rollout.npz")
    fig = _figure(13, 10)
    top, mid, bottom = fig.subplots(3, 1, gridspec_kw={"height_ratios": [3, 2.2, 1.2]})
    limits = np.degrees(geometry.hinge_limits)
    zoom = (rec.time >= ZOOM_SECONDS[0]) & (rec.time <= ZOOM_SECONDS[1])
    for name in analysis.FROG_LEG_JOINTS:
        h = list(geometry.hinge_names).index(name)
        theta = np.degrees(rec.hinge_q[:, 0, h])
        (line,) = top.plot(rec.time, theta, linewidth=1.4, label=name)
        mid.plot(rec.time[zoom], theta[zoom], ".-", color=line.get_color(), linewidth=1.4, markersize=3)
        for ax in (top, mid):
            for lim in limits[h]:
                ax.axhline(lim, color=line.get_color(), linestyle=":", linewidth=0.8)
    top.axvspan(rec.time[0], rec.time[0] + analysis.TRANSIENT_SECONDS, color="0.9", label="transient (left out)")
    top.axvspan(*ZOOM_SECONDS, color="tab:blue", alpha=0.08, label="zoomed below")
    _mark_arrival(top, rec)
    _mark_arrival(bottom, rec)
    for ax in (top, mid):
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_ylabel("joint angle (deg)")
        ax.grid(alpha=0.3)
    f = r["measures"]["frog"]
    top.set_title(
        f"{label} (seed {r['seed']} of {len(runs['frog'])}): stroke {f['stroke_frequency_hz']:.2f} Hz, fold depth "
        f"{f['fold_depth']:.2f}, alignment per stroke {f['alignment_per_stroke_deg']:.0f}°, knee range "
        f"{100 * f['joints']['knee_l']['range_fraction']:.0f} % of its limits",
        fontsize="medium",
    )
    mid.set_title(f"zoom: {ZOOM_SECONDS[0]:g} to {ZOOM_SECONDS[1]:g} s (dots: control steps)", fontsize="medium")
    mid.set_xlabel("time (s)")
    bottom.plot(rec.time, rec.distance[:, 0], color="black")
    bottom.set_ylabel("distance to light (m)")
    bottom.set_xlabel("time (s)")
    bottom.grid(alpha=0.3)
    handles, labels = top.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize="small")
    fig.suptitle(
        "Fig. 16 counterpart: the four left-leg joint angles (flexion positive, 0 = stretched, dotted: limits)"
    )
    fig.savefig(path)


def figure_frog_ranges(path, runs, geometries):
    """Per seed and joint: the range swept in the swimming phase (bar from min to max) within the limits."""
    from matplotlib.patches import Rectangle

    from warp_animats import analysis

    geometry = geometries["frog"]
    limits = np.degrees(geometry.hinge_limits)
    fig = _figure(12, 4.8)
    ax = fig.add_subplot()
    n = len(runs["frog"])
    width = 0.8 / n
    for j, name in enumerate(analysis.FROG_LEG_JOINTS):
        lo, hi = limits[list(geometry.hinge_names).index(name)]
        ax.add_patch(
            Rectangle((j - 0.45, lo), 0.9, hi - lo, color="0.92", zorder=0, label="movable range" if j == 0 else None)
        )
        for k, r in enumerate(runs["frog"]):
            m = r["measures"]["frog"]["joints"][name]
            x = j - 0.4 + (k + 0.5) * width
            ax.bar(
                x,
                m["max_deg"] - m["min_deg"],
                bottom=m["min_deg"],
                width=0.9 * width,
                color=f"C{k}",
                label=f"seed {r['seed']}" if j == 0 else None,
            )
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xticks(range(len(analysis.FROG_LEG_JOINTS)), analysis.FROG_LEG_JOINTS)
    ax.set_ylabel("joint angle (deg; flexion positive, 0 = stretched)")
    ax.set_title("Frog: range of each left-leg joint during the swimming phase, per seed (grey: joint limits)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper right", fontsize="small", ncol=2)
    fig.savefig(path)


def figure_fitness(path, runs, base):
    exps = [e for e in EXPERIMENTS if runs.get(e)]
    fig = _figure(5.5 * len(exps), 4.8)
    axes = np.atleast_1d(fig.subplots(1, len(exps)))
    fish_axes = []
    for ax, e in zip(axes, exps):
        curves = np.array([r["curve"]["best_so_far"] for r in runs[e]], dtype=np.float64)
        g = np.array(runs[e][0]["curve"]["generation"])
        for c in curves:
            ax.plot(g, c, color="tab:blue", alpha=0.35, linewidth=0.8)
        ax.fill_between(g, curves.min(0), curves.max(0), color="tab:blue", alpha=0.15, label="range over seeds")
        ax.plot(g, curves.mean(0), color="tab:blue", linewidth=2.0, label=f"mean of {len(curves)} seeds")
        if e in base:
            rnd = [v for v in base[e]["random"]["fitness"] if v is not None and math.isfinite(v)]
            ax.axhline(np.mean(rnd), color="tab:red", linestyle="--", label="random networks (mean)")
            if "wave" in base[e]:
                ax.axhline(
                    base[e]["wave"]["best_fitness"], color="tab:green", linestyle="--", label="best open-loop wave"
                )
            strokes = base[e].get("stroke", {}).get("measures", {})
            for name, color, style, label in (
                ("stroke", "tab:green", "--", "best open-loop stroke"),
                ("stroke_deep", "tab:olive", ":", "best deep open-loop stroke"),
            ):
                if name in strokes:
                    ax.axhline(strokes[name]["swim"]["fitness"], color=color, linestyle=style, label=label)
        ax.set_title(EXPERIMENTS[e][1])
        ax.set_xlabel("generation")
        ax.set_ylabel("best fitness so far (sum of distances, lower is better)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        if e in FISH:
            fish_axes.append(ax)
    if len(fish_axes) == 2:
        lo = min(a.get_ylim()[0] for a in fish_axes)
        hi = max(a.get_ylim()[1] for a in fish_axes)
        for a in fish_axes:
            a.set_ylim(lo, hi)
    fig.suptitle("Best fitness so far per generation, over seeds")
    fig.savefig(path)


def figure_amplitudes(path, runs, base):
    fig = _figure(13, 5.5)
    axes = fig.subplots(1, 2)
    offsets = {"muscle_fish": -0.2, "direct_fish": 0.2}
    colors = {"muscle_fish": "tab:orange", "direct_fish": "tab:blue"}
    for ax, key, label in zip(axes, ("plate_amplitude_deg", "hinge_amplitude_deg"), ("plate angle", "hinge angle")):
        names = None
        for e in FISH:
            if e not in runs or not runs[e]:
                continue
            arr = np.array([r["measures"]["oscillation"][key] for r in runs[e]])
            names = runs[e][0]["measures"]["oscillation"]["plate_names" if key.startswith("plate") else "hinge_names"]
            x = np.arange(arr.shape[1]) + offsets[e]
            ax.bar(
                x,
                arr.mean(0),
                width=0.38,
                color=colors[e],
                alpha=0.75,
                label=f"{EXPERIMENTS[e][1]} (evolved)",
                yerr=arr.std(0, ddof=1) if arr.shape[0] > 1 else None,
                capsize=3,
            )
            for row in arr:
                ax.plot(x, row, ".", color="black", markersize=3)
            if e in base:
                w = base[e]["wave"]["measures"]["oscillation"][key]
                ax.plot(x, w, "x", color=colors[e], markersize=9, markeredgewidth=2, label=f"{e}: best open-loop wave")
        if names is not None:
            ax.set_xticks(range(len(names)), names)
        ax.set_ylabel(f"{label} amplitude (deg)")
        ax.set_title(f"{label} amplitude in the swimming phase")
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize="small")
    fig.suptitle("Oscillation amplitude (half the 5-95 % range, detrended): bars mean ± std over seeds, dots seeds")
    fig.savefig(path)


# ----------------------------------------------------------------------------------------------------------------------
# report


def fmt(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if v == 0:
        return "0"
    mag = math.floor(math.log10(abs(v)))
    decimals = max(0, digits - 1 - mag)
    return f"{v:.{decimals}f}"


def pm(s: dict) -> str:
    return f"{fmt(s['mean'])} ± {fmt(s['std'])}"


def table(header, rows) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return [*out, ""]


SWIM_LABELS = {
    "fitness": "fitness Σ D(t) (m)",
    "mean_distance": "mean distance to light (m)",
    "final_fraction": "final distance / start",
    "mean_speed": "mean speed toward light (m/s)",
    "progress_along_line": "progress along start-light line (m)",
    "min_distance": "closest approach (m)",
    "saturated_commands": "share of commands within {margin} of 0 or 1 (bang-bang)",
}
OSC_LABELS = {
    "body_amplitude_deg": "body oscillation: mean plate-angle amplitude (deg)",
    "tail_amplitude_deg": "tail (plate 6) amplitude (deg)",
    "hinge_amplitude_mean_deg": "mean hinge amplitude (deg)",
    "frequency_hz": "undulation frequency (Hz)",
    "heading_drift_deg_per_s": "heading drift (deg/s)",
    "swim_window_s": "swimming phase measured (s)",
    "tilt_max_deg": "largest tilt of the plates from upright, swimming phase (deg)",
    "tilt_mean_deg": "mean tilt of the plates from upright, swimming phase (deg)",
    "body_amplitude_whole_deg": "body oscillation over the whole steady window (deg)",
    "hinge_amplitude_whole_mean_deg": "mean hinge amplitude over the whole steady window (deg)",
}
FROG_LABELS = {
    "range_fraction_mean": "mean joint range / limit range",
    "range_fraction_min": "smallest joint range / limit range",
    "approach_speed": "speed toward the light while swimming (m/s)",
    "stroke_frequency_hz": "stroke frequency (Hz)",
    "strokes": "strokes in the swimming phase",
    "distance_per_stroke": "distance per stroke (m)",
    "window_progress": "progress in the swimming phase (m)",
    "fold_time_fraction": "time folding (knee flexing)",
    "extend_time_fraction": "time extending (kick)",
    "hold_time_fraction": "time holding",
    "fold_share_of_motion": "fold / (fold + kick)",
    "hip_lead_knee_deg": "hip leads knee by (deg)",
    "alignment_deg": "alignment: min over t of max joint |angle| (deg)",
    "alignment_per_stroke_deg": "alignment per stroke, median (deg)",
    "aligned_time_fraction": "time with all joints within 15° of straight",
    "fold_depth": "fold depth: max over t of min joint angle / fold limit",
}


MUSCLE_TENSION_LABELS = {
    "tension_over_activation": "muscle tension / contracting force u = U s (eq. 8 / eq. 10), summed",
    "peak_tension_over_max": "peak muscle tension / U",
}


def per_seed(runs_e, get) -> str:
    return ", ".join(fmt(get(r)) for r in runs_e)


def muscle_gene_report(experiment: str, runs_e: list, settings: dict) -> list[str]:
    """The evolved muscle parameters of each seed's best animat, one row per network output (its first muscle;
    the muscles an output drives share its genes), with the scene's value; nothing without evolved muscles."""
    from warp_animats.scene import load_scene

    genes = settings.get("muscle_genes")
    if not genes or not runs_e or "muscles" not in runs_e[0]["summary"]:
        return []
    scene = load_scene(scene_source(experiment, settings))
    first = {}
    for m in scene.muscles:
        first.setdefault(m.command, m)
    rows = []
    for name, low, high in genes:
        for command in sorted(first):
            m = first[command]
            values = [r["summary"]["muscles"][m.name][name] for r in runs_e]
            own = m.rest_length_scale if name == "rest_length_scale" else getattr(m, name)
            rows.append(
                [
                    f"{m.name}: {name}",
                    f"[{low:g}, {high:g}]",
                    fmt(own),
                    pm(stats(values)),
                    ", ".join(fmt(v) for v in values),
                ]
            )
    seeds = ", ".join(str(r["seed"]) for r in runs_e)
    return [
        "Evolved muscle parameters of the best animat of each seed (per network output; the muscles an output "
        "drives, e.g. the left and the right copy, share them):",
        "",
        *table(["muscle: parameter", "range", "scene", "mean ± std", f"per seed ({seeds})"], rows),
    ]


def code_version_note(results: dict) -> list[str]:
    """A paragraph when some runs were evolved by another warp_animats version than the one that measured them."""
    here = results["versions"]["warp_animats"]
    made = sorted({str(r.get("code")) for rs in results["runs"].values() for r in rs} - {here})
    if not made:
        return []
    return [
        f"**Code versions differ.** Some runs were evolved by warp_animats {', '.join(made)}; this report was made "
        f"by {here}, which recomputed the baselines and every re-simulation (robustness, diagnostics) while the "
        "measures of the best networks come from the rollouts the runs recorded. Install the runs' version to "
        "regenerate the report as it was.",
        "",
    ]


def report_header(results: dict) -> str:
    """The report's first line: the command, the code version that made the report, its settings and where the
    numbers are (a report read months later must say which version to install to rerun it)."""
    s = results["settings"]
    return (
        f"Generated by `{results['command']}` with warp_animats {results['versions']['warp_animats']} (scale "
        f"`{s['scale']}`, device `{s['device']}`, {s['workers']} worker process(es) per run, seeds "
        f"{', '.join(map(str, s['seeds']))}) on {results['finished']}; every number below comes from "
        f"`{s['docs']}/results.json` of that command."
    )


def failed_evaluations(runs_e: list) -> str:
    """Failed evaluations over an experiment's runs, with their share of all its evaluations: "27 (0.36 %)"."""
    failed = sum(r["summary"]["failed_copies"] for r in runs_e)
    total = sum(r["summary"]["evaluations"] for r in runs_e)
    return f"{failed} ({100 * failed / total:.2g} %)" if total else ""


def report(results: dict) -> str:
    s = results["settings"]
    runs, agg, base, ver = results["runs"], results["aggregate"], results["baselines"], results["verdicts"]
    L = [
        report_header(results),
        "",
        *code_version_note(results),
        "### Budget",
        "",
    ]
    rows = []
    for e in s["experiments"]:
        b = s["budget"][e]
        r = runs.get(e, [])
        wall = sum(x["summary"]["wall_seconds"] for x in r)
        evals = r[0]["summary"]["evaluations"] if r else None
        rows.append(
            [
                e,
                f"`{shown_path(Path(scene_source(e, s))) if e in s.get('scenes', {}) else EXPERIMENTS[e][0]}`",
                b["generations"],
                b["subpop_size"],
                b["trials"],
                b["subpop_size"] * b["trials"],
                evals,
                b["episode_seconds"],
                f"{experiment_scene(e, s).simulation.dt * 1e3:g}",
                len(r),
                failed_evaluations(r),
                f"{wall / 60:.1f}",
            ]
        )
    L += table(
        [
            "experiment",
            "scene",
            "generations",
            "neurons / subpop",
            "trials",
            "networks / gen",
            "evaluations / run",
            "episode (s)",
            "physics step (ms)",
            "runs",
            "failed evaluations, all seeds",
            "evolution wall time, all seeds (min)",
        ],
        rows,
    )
    L += [
        f"Total evolution wall time {results['timing']['evolution_minutes']:.1f} min; baselines "
        f"{results['timing']['baseline_minutes']:.1f} min (cached after the first call). A failed evaluation is a "
        "copy whose state turned NaN or left the sane range of speed and distance (`warp_animats/rollout.py`); ESP "
        "counts it as the worst fitness. "
        "Measures (`warp_animats/analysis.py`): the first "
        f"{results['analysis']['transient_s']} s are a transient and left out; oscillation and stroke measures use the "
        f"swimming phase, from then until the animat first comes within {results['analysis']['arrival_fraction']} of "
        f"its start distance of the light (or the end); amplitude = half the 5-95 percentile range of the detrended "
        f"signal, averaged over segments of at least {results['analysis']['segment_seconds']} s and "
        f"{results['analysis']['segment_cycles']} cycles; success = final distance < "
        f"{results['analysis']['success_fraction']} of the start.",
        "",
    ]

    for e in s["experiments"]:
        if e not in agg:
            continue
        L += [f"### {EXPERIMENTS[e][1]} (`{e}`): best network of each seed", ""]
        rows = [
            [
                SWIM_LABELS[k].format(margin=results["analysis"]["saturation_margin"]),
                pm(agg[e]["swim"][k]),
                fmt(agg[e]["swim"][k]["min"]),
                fmt(agg[e]["swim"][k]["max"]),
                per_seed(runs[e], lambda r, k=k: r["measures"]["swim"][k]),
            ]
            for k in SWIM_KEYS
        ]
        rows.append(["success (seeds)", f"{agg[e]['swim']['success_count']} / {len(runs[e])}", "", "", ""])
        if e in FISH:
            rows += [
                [
                    OSC_LABELS[k],
                    pm(agg[e]["oscillation"][k]),
                    fmt(agg[e]["oscillation"][k]["min"]),
                    fmt(agg[e]["oscillation"][k]["max"]),
                    per_seed(runs[e], lambda r, k=k: r["measures"]["oscillation"][k]),
                ]
                for k in OSC_KEYS
            ]
            names = runs[e][0]["measures"]["oscillation"]["plate_names"]
            rows += [
                [
                    f"{n} amplitude (deg)",
                    pm(st),
                    fmt(st["min"]),
                    fmt(st["max"]),
                    per_seed(runs[e], lambda r, j=j: r["measures"]["oscillation"]["plate_amplitude_deg"][j]),
                ]
                for j, (n, st) in enumerate(zip(names, agg[e]["oscillation"]["plate_amplitude_deg"]))
            ]
        else:
            for j, st in agg[e]["frog"]["joints"].items():
                for k, label in (
                    ("range_fraction", "range / limit range"),
                    ("fold_fraction", "max / fold limit"),
                    ("min_deg", "min (deg)"),
                    ("max_deg", "max (deg)"),
                ):
                    rows.append(
                        [
                            f"{j}: {label}",
                            pm(st[k]),
                            fmt(st[k]["min"]),
                            fmt(st[k]["max"]),
                            per_seed(runs[e], lambda r, j=j, k=k: r["measures"]["frog"]["joints"][j][k]),
                        ]
                    )
            rows += [
                [
                    FROG_LABELS[k],
                    pm(agg[e]["frog"][k]),
                    fmt(agg[e]["frog"][k]["min"]),
                    fmt(agg[e]["frog"][k]["max"]),
                    per_seed(runs[e], lambda r, k=k: r["measures"]["frog"][k]),
                ]
                for k in FROG_KEYS
            ]
            if all("muscle" in r["measures"] for r in runs[e]):
                for k, label in MUSCLE_TENSION_LABELS.items():
                    st = stats([r["measures"]["muscle"][k] for r in runs[e]])
                    rows.append(
                        [
                            label,
                            pm(st),
                            fmt(st["min"]),
                            fmt(st["max"]),
                            per_seed(runs[e], lambda r, k=k: r["measures"]["muscle"][k]),
                        ]
                    )
        seeds = ", ".join(str(r["seed"]) for r in runs[e])
        L += table(["measure", "mean ± std", "min", "max", f"per seed ({seeds})"], rows)
        L += muscle_gene_report(e, runs[e], s)

    if "claim1" in ver:
        c = ver["claim1"]
        L += ["### Claim 1: oscillation ratio, muscle fish ÷ direct fish (per seed)", ""]
        rows = []
        for k, label in CLAIM1_AMPLITUDES:
            r = c["ratios"][k]
            rows.append(
                [
                    label,
                    pm(r),
                    fmt(r["geometric_mean"]),
                    fmt(r["min"]),
                    fmt(r["max"]),
                    f"{r['above_1']} / {r['n']}",
                    fmt(r["sign_test_p"]),
                    fmt(r["rank_sum_p"]),
                    ", ".join(fmt(v) for v in r["per_seed"].values()),
                ]
            )
        L += table(
            [
                "amplitude",
                "ratio mean ± std",
                "geometric mean",
                "min",
                "max",
                "seeds > 1",
                "sign test p",
                "rank-sum p",
                "per seed",
            ],
            rows,
        )
        L += [
            f"Criterion: {c['criterion']}. **Verdict: {c['verdict']}.** Beside the criterion, not in it: sign test "
            "p, the one-sided chance of so many seeds above 1 were each ratio as likely below 1 (exact binomial); "
            "rank-sum p, the one-sided chance that the muscle fish's amplitudes rank this far above the direct "
            "fish's were both one population (exact Mann-Whitney, every run of each fish, unpaired).",
            "",
        ]

    fish = [e for e in FISH if e in agg and e in base]
    if fish:
        L += ["### Evolved fish vs baselines", ""]
        rows = []
        for e in fish:
            rnd = aggregate(base[e]["random"]["measures"], e)
            w = base[e]["wave"]
            ws, wo = w["measures"]["swim"], w["measures"]["oscillation"]
            a = agg[e]
            rows.append(
                [
                    e,
                    f"evolved ({len(runs[e])} seeds)",
                    pm(a["swim"]["fitness"]),
                    pm(a["swim"]["final_fraction"]),
                    pm(a["swim"]["mean_speed"]),
                    pm(a["oscillation"]["body_amplitude_deg"]),
                    pm(a["oscillation"]["frequency_hz"]),
                ]
            )
            rows.append(
                [
                    e,
                    f"random networks ({base[e]['random']['networks']}, {base[e]['random']['failed']} failed)",
                    pm(rnd["swim"]["fitness"]),
                    pm(rnd["swim"]["final_fraction"]),
                    pm(rnd["swim"]["mean_speed"]),
                    pm(rnd["oscillation"]["body_amplitude_deg"]),
                    pm(rnd["oscillation"]["frequency_hz"]),
                ]
            )
            b = w["best"]
            rows.append(
                [
                    e,
                    f"best open-loop wave (A {fmt(b['amplitude'])}, f {fmt(b['frequency_hz'])} Hz, lag "
                    f"{fmt(b['lag_rad'])} rad; {w['evaluated']} waves)",
                    fmt(ws["fitness"]),
                    fmt(ws["final_fraction"]),
                    fmt(ws["mean_speed"]),
                    fmt(wo["body_amplitude_deg"]),
                    fmt(wo["frequency_hz"]),
                ]
            )
        L += table(
            [
                "fish",
                "controller",
                "fitness Σ D(t) (m)",
                "final distance / start",
                "speed (m/s)",
                "body oscillation (deg)",
                "frequency (Hz)",
            ],
            rows,
        )
        L += ["Best wave of the coarse grid at each frequency (over amplitude and lag):", ""]
        freqs = [p["frequency_hz"] for p in base[fish[0]]["wave"]["per_frequency"]]
        rows = []
        for e in fish:
            per = base[e]["wave"]["per_frequency"]
            rows.append([f"{e}: fitness", *[fmt(p["fitness"]) for p in per]])
            rows.append([f"{e}: final distance / start", *[fmt(p["final_fraction"]) for p in per]])
            rows.append([f"{e}: (A, lag rad)", *[f"{fmt(p['amplitude'])}, {fmt(p['lag_rad'])}" for p in per]])
        L += table(["wave", *[f"{fmt(f)} Hz" for f in freqs]], rows)
        for e in fish:
            v = ver.get(f"{e}_vs_baselines")
            if v:
                L.append(
                    f"- `{e}`: {v['seeds_better_than_random_mean']} / {v['seeds']} seeds beat the mean random "
                    f"network, {v['seeds_better_than_best_random']} / {v['seeds']} the best random network, "
                    f"{v['seeds_better_than_wave']} / {v['seeds']} the best open-loop wave (lower fitness)."
                )
        L.append("")

    if "frog" in agg and "frog" in base:
        L += frog_baseline_report(agg["frog"], base["frog"], ver.get("frog_vs_baselines"), len(runs["frog"]))
    if "claim2" in ver:
        c = ver["claim2"]
        L += ["### Claim 2: the frog's stroke (criteria per seed)", ""]
        keys = [k for k in c["counts"] if k != "all"]
        rows = [[seed] + [fmt(ch[k]) for k in keys] + [fmt(ch["all"])] for seed, ch in c["per_seed"].items()]
        rows.append(
            ["seeds meeting it"]
            + [f"{c['counts'][k]} / {c['seeds']}" for k in keys]
            + [f"{c['counts']['all']} / {c['seeds']}"]
        )
        L += table(["seed", *keys, "all"], rows)
        crit = FROG_CRITERIA
        L += [
            f"Criteria: folds = fold depth ≥ {crit['fold_depth_min']}; aligns = alignment per stroke ≤ "
            f"{crit['alignment_per_stroke_max_deg']}°; strokes = ≥ {crit['strokes_min']} strokes in the swimming "
            f"phase; large knee motion = knee range ≥ {crit['knee_range_fraction_min']} of its limits; "
            f"toward light = final distance < start. **Verdict: {c['verdict']}** (holds: a majority of seeds "
            "meets all criteria).",
            "",
        ]
    if "frog_joint_range" in ver:
        c = ver["frog_joint_range"]
        smallest = ", ".join(f"{fmt(v['range_fraction'])} ({v['smallest_joint']})" for v in c["per_seed"].values())
        L += [
            f"**Most of each joint's range:** {c['criterion']} in {c['seeds_meeting']} / {c['seeds']} seeds; the "
            f"smallest joint's range fraction per seed ({', '.join(c['per_seed'])}): {smallest}. "
            f"**Verdict: {c['verdict']}** (holds: a majority of seeds).",
            "",
        ]
    if results.get("diagnostics", {}).get("frog_knee"):
        d = results["diagnostics"]["frog_knee"]
        L += ["### Diagnostics: can the frog's muscles unfold a folded leg?", ""]
        rows = [
            [m, *[fmt(1000 * d["moment_arm_m"][m][str(a)]) for a in ARM_ANGLES_DEG], fmt(d["sign_change_deg"][m])]
            for m in d["moment_arm_m"]
        ]
        header = ["muscle", *[f"arm at {a:g}° (mm)" for a in ARM_ANGLES_DEG], "arm changes sign at (deg; n/a: never)"]
        L += table(header, rows)
        L += [
            "Moment arm about the joint per newton of tension, from the scene's attachment points, with that "
            "joint alone turned (positive flexes it; knee and ankle fold to 150°). Open loop: the hip, knee and "
            "ankle flexors fold the leg for 1 s, then one muscle acts alone for 1 s:",
            "",
        ]
        L += table(
            ["then acting alone", "knee after the fold (deg)", "knee 1 s later (deg)"],
            [[n, fmt(v["knee_after_fold_deg"]), fmt(v["knee_after_1s_alone_deg"])] for n, v in d["open_loop"].items()],
        )
    figures = [
        ("fig13_plate_angles.png", "plate angles vs the start-light line, best muscle fish and best direct fish"),
        ("oscillation_amplitudes.png", "plate and hinge amplitudes per seed, muscle vs direct, with the waves"),
        ("fig16_frog_joints.png", "the best frog's four left-leg joint angles"),
        ("fig16_frog_joints_deepest.png", "the same for the frog whose legs fold furthest (if not the best)"),
        ("frog_joint_ranges.png", "the range each left-leg joint sweeps, per frog seed"),
        ("fitness_curves.png", "best fitness so far per generation over seeds, with the baselines"),
    ]
    L += scene_muscle_report(results.get("scene_muscle_rerun", {}))
    L += transfer_report(results.get("timestep_transfer", {}))
    L += ["### Figures (in `" + s["docs"] + "`)", ""]
    docs = ROOT / s["docs"] if not Path(s["docs"]).is_absolute() else Path(s["docs"])
    L += [f"- `{name}`: {text}." for name, text in figures if (docs / name).is_file()]
    L.append("")
    return "\n".join(L)


FROG_BASELINE_COLUMNS = (
    ("swim", "fitness", "fitness Σ D(t) (m)"),
    ("swim", "final_fraction", "final distance / start"),
    ("frog", "approach_speed", "speed toward the light while swimming (m/s)"),
    ("frog", "range_fraction_mean", "mean joint range / limits"),
    ("frog", "range_fraction_min", "smallest joint range / limits"),
    ("frog", "fold_depth", "fold depth"),
    ("frog", "stroke_frequency_hz", "stroke frequency (Hz)"),
)


def frog_baseline_report(a: dict, b: dict, v: dict | None, seeds: int) -> list[str]:
    """The frog against random networks and the open-loop strokes (``a``: aggregate of the evolved frogs, ``b``:
    the frog's baselines, ``v``: its ``frog_vs_baselines`` verdict)."""
    rnd = aggregate(b["random"]["measures"], "frog")
    rows = [
        [f"evolved ({seeds} seeds)", *[pm(a[g][k]) for g, k, _ in FROG_BASELINE_COLUMNS]],
        [
            f"random networks ({b['random']['networks']}, {b['random']['failed']} failed)",
            *[pm(rnd[g][k]) for g, k, _ in FROG_BASELINE_COLUMNS],
        ],
    ]
    st = b.get("stroke")
    labels = {"stroke": "best open-loop stroke", "stroke_deep": "best deep open-loop stroke"}
    for name, m in (st or {}).get("measures", {}).items():
        k = st[name]
        rows.append(
            [
                f"{labels[name]} ({fmt(k['frequency_hz'])} Hz, fold share {fmt(k['fold_share'])}, level "
                f"{fmt(k['level'])}, ankle-toe {'kicks' if k['ankle_toe_kicks'] else 'rests'})",
                *[fmt(m[g][key]) for g, key, _ in FROG_BASELINE_COLUMNS],
            ]
        )
    L = ["### Frog vs baselines", ""]
    L += table(["frog", *[label for _, _, label in FROG_BASELINE_COLUMNS]], rows)
    if st:
        L += [
            f"Open-loop strokes: {st['evaluated']} square-wave fold-and-kick strokes (the hip, knee and ankle flexors "
            "pull for a share of each period, then the extensors; both legs alike; `warp_animats/open_loop.py`), "
            f"{st['failed']} failed, {st['deep_count']} deep (every leg joint sweeps ≥ {st['deep_range']} of its "
            f"range), {fmt(st['forward_fraction'])} of them end closer to the light than they start. An open-loop "
            "stroke cannot steer or stop, so its fitness also pays for swimming past the light; the speed while "
            "swimming (until it first comes within the arrival fraction of the light) compares strokes without "
            "that. Best stroke per frequency:",
            "",
        ]
        ok = [r for r in st["strokes"] if not r["failed"]]
        freqs = sorted({r["frequency_hz"] for r in ok})
        rows = []
        best = [min((r for r in ok if r["frequency_hz"] == f), key=lambda r: r["fitness"]) for f in freqs]
        rows.append(["lowest fitness", *[fmt(r["fitness"]) for r in best]])
        rows.append(["smallest joint range / limits of that stroke", *[fmt(r["range_fraction_min"]) for r in best]])
        fastest = [max((r for r in ok if r["frequency_hz"] == f), key=lambda r: r["approach_speed"]) for f in freqs]
        rows.append(["highest speed while swimming (m/s)", *[fmt(r["approach_speed"]) for r in fastest]])
        rows.append(["smallest joint range / limits of that stroke", *[fmt(r["range_fraction_min"]) for r in fastest]])
        deep = [
            [r for r in ok if r["frequency_hz"] == f and r["range_fraction_min"] >= st["deep_range"]] for f in freqs
        ]
        rows.append(
            ["fastest deep stroke (m/s)", *[fmt(max(r["approach_speed"] for r in d)) if d else "-" for d in deep]]
        )
        L += table(["stroke", *[f"{fmt(f)} Hz" for f in freqs]], rows)
    if v:
        line = (
            f"- Evolved frogs: {v['seeds_better_than_random_mean']} / {v['seeds']} seeds beat the mean random network, "
            f"{v['seeds_better_than_best_random']} / {v['seeds']} the best random network"
        )
        for name in ("stroke", "stroke_deep"):
            if f"seeds_better_than_{name}" in v:
                line += (
                    f"; {v[f'seeds_better_than_{name}']} / {v['seeds']} the {labels[name]} in fitness and "
                    f"{v[f'seeds_faster_than_{name}']} / {v['seeds']} in speed while swimming"
                )
        L += [line + ".", ""]
    return L


#: Offsets of the light (m, across the start-light line) for the sensitivity check of ``timestep_transfer``.
LIGHT_OFFSETS = (1e-5, 1e-3)


def timestep_transfer(settings, *, factors=(1, 2, 4), offsets=LIGHT_OFFSETS) -> dict:
    """Each run's best network re-simulated with the run's physics step divided by 1, 2 and 4 (same control period),
    and at the run's step with the light moved sideways by each of ``offsets``.

    Evolution may exploit the error of the time step (see ``scripts/timestep_study.py``); a swim that
    survives a four times finer step is a property of the model, not of its discretisation. The light offsets tell
    the two apart from plain sensitivity: a closed loop whose fitness changes as much when the light moves by 10 um
    as when the step is halved is chaotic, and its evolved fitness is partly luck of one trajectory.
    """
    from warp_animats.rollout import Evaluator
    from warp_animats.run import load_best, scene_with_light_moved, scene_with_step_divided

    out = {}
    for experiment in settings["experiments"]:
        rows = []
        for seed in settings["seeds"]:
            folder = settings["out"] / experiment / f"seed{seed}"
            if not (folder / "best.npz").is_file():
                continue
            # cached beside the run, keyed by its best network: a report-only call then recomputes nothing
            cache = folder / "timestep_transfer.json"
            key = {
                "best_sha256": hashlib.sha256((folder / "best.npz").read_bytes()).hexdigest(),
                "code": code_versions(),
                "factors": list(factors),
                "offsets": list(offsets),
            }
            cached = json.loads(cache.read_text()) if cache.is_file() else None
            if cached is not None and cached.get("key") == key:
                rows.append(cached["row"])
                continue
            genome, shape, scene, _, _ = load_best(folder)
            row = {"seed": seed, "fitness": [], "final_fraction": [], "offset_fitness": []}
            for d in offsets:
                ev = Evaluator(scene_with_light_moved(scene, (0.0, d, 0.0)), capacity=1, device="cpu")
                row["offset_fitness"].append(float(ev.evaluate(genome[None, :], shape=shape).fitness[0]))
            for k in factors:
                ev = Evaluator(scene_with_step_divided(scene, k), capacity=1, device="cpu")
                res = ev.evaluate(genome[None, :], shape=shape)
                start = float(np.linalg.norm(np.asarray(scene.light) - ev.animat.rest_tracked_point()))
                row["fitness"].append(float(res.fitness[0]))
                row["final_fraction"].append(float(res.final_distance[0] / start))
            cache.write_text(json.dumps({"key": key, "row": row}, indent=1))
            rows.append(row)
        out[experiment] = {"factors": list(factors), "offsets": list(offsets), "runs": rows}
    return out


def scene_muscle_rerun(settings, runs: dict, geometries: dict) -> dict:
    """Each evolved-muscle run's best network re-simulated with the scene's own muscles: how much of its swim and
    stroke it owes to the muscles evolved with it. Empty without evolved muscles."""
    from warp_animats.rollout import Evaluator
    from warp_animats.run import load_best, load_run_scene, read_config

    out = {}
    if not settings.get("muscle_genes"):
        return out
    for experiment in settings["experiments"]:
        rows = []
        for r in runs.get(experiment, []):
            folder = Path(r["folder"])
            cfg = read_config(folder)
            if cfg.muscle_genes is None:
                continue
            genome, shape, _, _, _ = load_best(folder)
            scene = load_run_scene(folder, cfg)  # the scene as run, with its own muscles
            res = Evaluator(scene, capacity=1, device="cpu").evaluate(genome[None, :], shape=shape, record=[0])
            measures = measures_of(experiment, geometries[experiment], res.recording)
            rows.append(
                {
                    "seed": r["seed"],
                    "fitness": float(res.fitness[0]),
                    "evolved_fitness": fixed_start_fitness(r),
                    "measures": measures,
                    "evolved_measures": r["measures"],
                }
            )
        if rows:
            out[experiment] = rows
    return out


def scene_muscle_report(rerun: dict) -> list[str]:
    L = []
    for e, rows in rerun.items():
        L += [
            f"### {EXPERIMENTS[e][1]}: the evolved networks with the scene's muscles",
            "",
            "Each seed's best network re-simulated with the scene's muscles instead of those evolved with it "
            "(evolved → scene's):",
            "",
        ]
        body = []
        for x in rows:
            a, b = x["evolved_measures"], x["measures"]
            cells = [x["seed"], f"{fmt(x['evolved_fitness'])} → {fmt(x['fitness'])}"]
            cells.append(f"{fmt(a['swim']['final_fraction'])} → {fmt(b['swim']['final_fraction'])}")
            if "frog" in a:
                for j in a["frog"]["joints"]:
                    ra, rb = a["frog"]["joints"][j]["range_fraction"], b["frog"]["joints"][j]["range_fraction"]
                    cells.append(f"{fmt(ra)} → {fmt(rb)}")
                cells.append(f"{fmt(a['frog']['fold_depth'])} → {fmt(b['frog']['fold_depth'])}")
            body.append(cells)
        header = ["seed", "fitness Σ D(t) (m)", "final distance / start"]
        if rows and "frog" in rows[0]["measures"]:
            header += [f"{j} range / limits" for j in rows[0]["measures"]["frog"]["joints"]] + ["fold depth"]
        L += table(header, body)
    return L


def transfer_report(transfer: dict) -> list[str]:
    if not transfer:
        return []
    L = [
        "### Robustness of the evolved swims to the physics time step",
        "",
        "Each best network re-simulated with its run's physics step (the budget's) divided by 1, 2 and 4 (the control "
        "period unchanged): fitness (summed distance) and final distance / start; and the fitness at the run's step "
        "with the light "
        "moved sideways by a few micrometres and a millimetre. A swim whose numbers hold at the finer steps is a "
        "property of the model; one that falls apart was (partly) found in the discretisation error - unless it "
        "falls apart as much when the light moves by micrometres, which says the closed loop is chaotic and its "
        "evolved fitness partly the luck of one trajectory.",
        "",
    ]
    rows = []
    for experiment, t in transfer.items():
        for r in t["runs"]:
            rows.append(
                [
                    experiment,
                    r["seed"],
                    " / ".join(fmt(v, 4) for v in r["fitness"]),
                    " / ".join(fmt(v, 3) for v in r["final_fraction"]),
                    " / ".join(fmt(v, 4) for v in r.get("offset_fitness", [])) or "-",
                ]
            )
    first = next(iter(transfer.values()))
    dts = " / ".join(f"dt/{k}" for k in first["factors"])
    moves = " / ".join(f"{d * 1e3:g} mm" for d in first.get("offsets", []))
    L += table(
        [
            "experiment",
            "seed",
            f"fitness at {dts}",
            f"final distance / start at {dts}",
            f"fitness with the light moved {moves}",
        ],
        rows,
    )
    return L


def splice(markdown: Path, scale: str, text: str) -> bool:
    """Replaces the text between this scale's markers in ``markdown``; False if the file or markers are missing."""
    if markdown is None or not markdown.is_file():
        return False
    doc = markdown.read_text()
    begin, end = MARK_BEGIN.format(scale=scale), MARK_END.format(scale=scale)
    i, j = doc.find(begin), doc.find(end)
    if i < 0 or j < i:
        return False
    markdown.write_text(doc[: i + len(begin)] + "\n" + text.rstrip() + "\n" + doc[j:])
    return True


# ----------------------------------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    t_start = time.perf_counter()
    settings = resolve_settings(args)
    from warp_animats import analysis
    from warp_animats.run import versions

    settings["out"].mkdir(parents=True, exist_ok=True)
    if not args.skip_runs:
        run_all(settings, progress=args.progress)
    geometries = experiment_geometries(settings)
    runs = analyse_runs(settings, geometries)
    base = baselines(settings, geometries)
    agg = {e: aggregate([r["measures"] for r in runs[e]], e) for e in runs if runs[e]}
    ver = verdicts(runs, base)
    diagnostics = {"frog_knee": knee_diagnostics(settings)} if "frog" in settings["experiments"] else {}
    transfer = timestep_transfer(settings)
    muscle_rerun = scene_muscle_rerun(settings, runs, geometries)
    docs = settings["docs"]
    docs.mkdir(parents=True, exist_ok=True)
    if all(runs.get(e) for e in FISH):
        figure_plate_angles(docs / "fig13_plate_angles.png", runs, geometries)
        figure_amplitudes(docs / "oscillation_amplitudes.png", runs, base)
    if runs.get("frog"):
        figure_frog_joints(docs / "fig16_frog_joints.png", runs, geometries)
        deepest = deepest_run(runs["frog"])
        if deepest is not best_run(runs["frog"]):
            figure_frog_joints(
                docs / "fig16_frog_joints_deepest.png", runs, geometries, run=deepest, label="deepest-folding frog"
            )
        else:  # a figure left by an earlier call would be listed in the report
            (docs / "fig16_frog_joints_deepest.png").unlink(missing_ok=True)
        figure_frog_ranges(docs / "frog_joint_ranges.png", runs, geometries)
    if any(runs.values()):
        figure_fitness(docs / "fitness_curves.png", runs, base)
    evolution_s = sum(r["summary"]["wall_seconds"] for rs in runs.values() for r in rs)
    results = {
        "command": command_line(settings),
        "finished": time.strftime("%Y-%m-%d %H:%M"),
        "settings": {k: shown_path(v) if isinstance(v, Path) else v for k, v in settings.items()},
        "analysis": {
            "transient_s": analysis.TRANSIENT_SECONDS,
            "success_fraction": analysis.SUCCESS_FRACTION,
            "arrival_fraction": analysis.ARRIVAL_FRACTION,
            "saturation_margin": analysis.SATURATION_MARGIN,
            "segment_seconds": analysis.SEGMENT_SECONDS,
            "segment_cycles": analysis.SEGMENT_CYCLES,
            "aligned_deg": analysis.ALIGNED_DEG,
            "moving_deg_per_s": analysis.MOVING_DEG_PER_S,
        },
        "timing": {
            "evolution_minutes": evolution_s / 60.0,
            "baseline_minutes": sum(b.get("seconds", 0.0) for b in base.values()) / 60.0,
            "this_call_minutes": (time.perf_counter() - t_start) / 60.0,
        },
        "versions": versions(),
        "runs": runs,
        "aggregate": agg,
        "baselines": base,
        "verdicts": ver,
        "diagnostics": diagnostics,
        "timestep_transfer": transfer,
        "scene_muscle_rerun": muscle_rerun,
    }
    results = json_safe(results, drop=("recording",))
    (docs / "results.json").write_text(json.dumps(results, indent=1))
    text = report(results)
    (docs / "report.md").write_text(text + "\n")
    print(text)
    if splice(settings["markdown"], settings["scale"], text):
        print(f"wrote the report into {settings['markdown']}", file=sys.stderr)
    print(
        f"results: {docs / 'results.json'}; this call took {(time.perf_counter() - t_start) / 60:.1f} min",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
