"""The settings of a reproduction: its experiments, the CPU and paper budgets, and the command line resolved into one
settings dict.

Guarantees: :func:`resolve_settings` of the parsed :func:`build_parser` arguments and :func:`command_line` of the
result are inverse (the command a report prints resolves to the same settings); a ``--scene`` variant is refused
unless it keeps the joints, actuators and outputs of the shipped scene; every experiment runs the scene
:func:`experiment_scene` returns (the budget's episode and physics step).
"""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path

__all__ = [
    "CPU_BUDGET",
    "EXPERIMENTS",
    "FISH",
    "PAPER_BUDGET",
    "ROOT",
    "build_parser",
    "command_line",
    "experiment_scene",
    "resolve_settings",
    "run_config",
    "scene_overrides",
    "scene_source",
    "shown_path",
]

#: The checkout warp_animats runs from (editable install): default folders and the paths results.json names are
#: relative to it.
ROOT = Path(__file__).resolve().parents[2]


#: Experiment name -> (scene, label).
EXPERIMENTS = {
    "muscle_fish": ("plate_fish", "plate fish, elastic-spring muscles"),
    "direct_fish": ("plate_fish_direct", "plate fish, joints driven directly"),
    "frog": ("frog", "frog, viscoelastic muscles"),
}


FISH = ("muscle_fish", "direct_fish")


#: The CPU budget (2 cores, well under an hour for 15 runs): the fish get the paper's population and episode with 20
#: of its 50 generations; the frog gets the fish's population (10 neurons per subpopulation instead of 500) and 15
#: generations instead of 500. At the scenes' own physics steps (0.4.0: 10 ms for the muscle fish, 2.5 ms for the
#: frog, 0.625 ms for the servo-driven fish; each within the step study's 1 % criterion; 0.3.0 ran at twice the
#: scenes' 0.625 ms); the robustness table re-simulates every best network at 1/2 and 1/4 of it.
CPU_BUDGET = {
    "muscle_fish": {"generations": 20, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 1},
    "direct_fish": {"generations": 20, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 1},
    "frog": {"generations": 15, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0, "step_multiple": 1},
}


def _paper_budget() -> dict:
    """The paper's settings, as the shipped scenes state them (``[evolution]``, ``episode_seconds``): one source."""
    from warp_animats.scene import load_scene

    out = {}
    for experiment, (name, _) in EXPERIMENTS.items():
        scene = load_scene(name)
        evo = scene.evolution
        out[experiment] = {
            "generations": evo.generations,
            "subpop_size": evo.subpop_size,
            "trials": evo.trials,
            "episode_seconds": scene.simulation.episode_seconds,
        }
    return out


#: The paper's budget: each shipped scene's own ``[evolution]`` settings and episode.
PAPER_BUDGET = _paper_budget()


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
        help="evolve at the scenes' own physics step (since 0.4.0 the CPU budget's too: the option only names the "
        "scale '<scale>-scenestep', with its own folders and report markers)",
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


def experiment_scene(experiment: str, settings):
    """The scene as the experiment's runs simulate it (episode length and physics step of the budget)."""
    from warp_animats.run import scene_with_episode, scene_with_step_multiplied
    from warp_animats.scene import load_scene

    b = settings["budget"][experiment]
    scene = scene_with_episode(load_scene(scene_source(experiment, settings)), b["episode_seconds"])
    return scene_with_step_multiplied(scene, int(b.get("step_multiple", 1)))
