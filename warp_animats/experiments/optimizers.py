"""``scripts/compare_optimizers.py``: optimizers side by side on the swimmers at equal evaluations.

Each arm is a setting of ``run_esp.py`` (:class:`warp_animats.run.RunConfig`); every (scene, arm, seed) is one run
folder, run, resumed or skipped as :mod:`warp_animats.experiments.runs` does for a reproduction. The table gives per
scene and arm the best fitness (the summed distance to the light, lower is better), the final distance, the success
count (final distance below :data:`warp_animats.analysis.SUCCESS_FRACTION` of the start) and the tail-beat frequency,
with exact two-sided tests against the first arm (Mann-Whitney U on the values, Fisher on the counts).

Guarantees: the arms of one scene spend the same number of evaluations to within one CMA-ES generation (the count
each run made is in the table); a folder holding a run with other settings (but device and workers) is refused, a
finished run is never evolved again, so a stopped command continues where it stopped; the report is
:func:`markdown` of the ``results.json`` written beside it.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis import SUCCESS_FRACTION
from ..jsonsafe import json_safe
from .stats import count_p, rank_sum_p, stats

__all__ = ["ARMS", "Arm", "arm_config", "build_parser", "collect", "main", "markdown", "run_one"]


@dataclass(frozen=True)
class Arm:
    """One optimizer setting. ``trials`` / ``mutation_rate`` None: the scene's / ESP's default (10 / 0.4)."""

    description: str
    optimizer: str = "esp"
    trials: int | None = None
    mutation_rate: float = 0.4


#: The arms, in the order of the table; the first is the reference of the tests.
ARMS = {
    "esp": Arm("ESP as shipped: the scene's subpopulations, 10 trials per neuron, mutation rate 0.4"),
    "esp_fixed": Arm(
        "ESP as fixed on the double pole: 1 trial per neuron, every offspring mutated (10x the generations)",
        trials=1,
        mutation_rate=1.0,
    ),
    "cma": Arm("CMA-ES (the cmaes library, IPOP), its default population 4 + floor(3 ln n), sigma0 1", "cma"),
    "esp_mut1": Arm("ESP with 10 trials per neuron and every offspring mutated", mutation_rate=1.0),
}


def arm_config(
    arm: str,
    scene_name: str,
    seed: int,
    *,
    evaluations: int,
    episode_seconds: float | None,
    step_multiple: int,
    subpop_size: int | None = None,
    device: str = "cpu",
    workers: int = 1,
):
    """The :class:`~warp_animats.run.RunConfig` of ``arm`` on a scene for a budget of ``evaluations``;
    ``subpop_size`` None: the scene's (ESP arms)."""
    from ..cma import CMAConfig
    from ..network import NetworkShape
    from ..run import RunConfig
    from ..scene import load_scene

    if arm not in ARMS:
        raise ValueError(f"--arms: unknown arm {arm!r} (arms: {', '.join(ARMS)})")
    a = ARMS[arm]
    scene = load_scene(scene_name)
    evo, hidden = scene.evolution, scene.controller.hidden
    if a.optimizer == "cma":
        shape = NetworkShape(scene.n_inputs, hidden, scene.n_outputs)
        per_generation, trials = CMAConfig(n_dim=shape.genome_size).first_popsize, 1
        subpop = per_generation
    else:
        trials = a.trials or evo.trials
        subpop = subpop_size or evo.subpop_size
        per_generation = subpop * trials
    generations = max(1, round(evaluations / per_generation))
    if evaluations < per_generation:
        raise ValueError(
            f"--evaluations {evaluations} is below one generation of arm {arm!r} on {scene_name} ({per_generation} "
            "evaluations): give more"
        )
    cfg = RunConfig(
        scene=scene_name,
        generations=generations,
        subpop_size=subpop,
        trials=trials,
        hidden=hidden,
        stagnation=evo.stagnation,
        seed=int(seed),
        device=device,
        episode_seconds=episode_seconds or scene.simulation.episode_seconds,
        workers=workers,
        usd=False,
        step_multiple=int(step_multiple),
        optimizer=a.optimizer,
        mutation_rate=a.mutation_rate,
    )
    from ..run import RunError, cma_config, esp_config, scene_for_run

    try:  # the optimizer's own checks, before any run starts
        (cma_config if cfg.optimizer == "cma" else esp_config)(cfg, scene_for_run(scene, cfg))
    except (RunError, ValueError) as e:
        raise ValueError(f"arm {arm!r} on {scene_name}: {e}") from None
    return cfg


def run_one(folder: str, cfg_dict: dict) -> tuple[str, float]:
    """Runs, resumes or skips the run of ``cfg_dict`` in ``folder`` (in a worker process); returns what was done
    and its seconds."""
    import warp as wp

    wp.config.quiet = True
    from ..run import Run, RunConfig, prepare_folder
    from .runs import settings_difference

    folder, cfg = Path(folder), RunConfig(**cfg_dict)
    begun = (folder / "config.json").is_file()
    if begun:
        diff = settings_difference(folder, cfg)
        if diff:
            raise ValueError(
                f"{folder} holds a run with other settings (as run, as asked): {diff}: use another --out, or the "
                "options that made it"
            )
        if (folder / "summary.json").is_file():
            return "done", 0.0
    t0 = time.perf_counter()
    if not begun:
        prepare_folder(cfg, folder)
    run = Run(folder, progress=False)
    run.evolve()
    run.finish(usd=False)
    return ("resumed" if begun else "ran"), time.perf_counter() - t0


def _curve(folder: Path) -> list[list[float]]:
    with open(folder / "log.csv", newline="") as f:
        return [[int(r["evaluations"]), float(r["best_so_far"])] for r in csv.DictReader(f)]


def _run_record(folder: Path) -> dict:
    s = json.loads((folder / "summary.json").read_text())
    kin = s.get("kinematics") or {}
    return {
        "folder": folder.name,
        "evaluations": s["evaluations"],
        "generations": s["generations"],
        "fitness": s["best_fitness"],
        "final_distance_fraction": s["final_distance_fraction"],
        "success": bool(s["final_distance_fraction"] < SUCCESS_FRACTION),
        "frequency_hz": kin.get("beat_frequency_hz"),
        "strouhal": kin.get("strouhal"),
        "wall_seconds": s["wall_seconds"],
        "env_steps_per_second": s["env_steps_per_second"],
        "curve": _curve(folder),
    }


def _p_values(first: list[dict], other: list[dict]) -> dict:
    f1, f2 = [r["fitness"] for r in first], [r["fitness"] for r in other]
    s1, s2 = sum(r["success"] for r in first), sum(r["success"] for r in other)
    return {
        "fitness": rank_sum_p(f1, f2, alternative="two-sided"),
        "frequency_hz": rank_sum_p(
            [r["frequency_hz"] for r in first], [r["frequency_hz"] for r in other], alternative="two-sided"
        ),
        "success": count_p(s1, len(first), s2, len(other)),
    }


def collect(settings: dict) -> dict:
    """The results of the finished runs of ``settings`` (per scene, per arm: the runs and their statistics)."""
    out = {"settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in settings.items()}, "scenes": {}}
    arms = settings["arms"]
    for scene in settings["scenes"]:
        per_arm = {}
        for arm in arms:
            runs = [_run_record(Path(settings["out"]) / scene / arm / f"seed{s}") for s in settings["seeds"]]
            per_arm[arm] = {
                "description": ARMS[arm].description,
                "runs": runs,
                "fitness": stats([r["fitness"] for r in runs]),
                "final_distance_fraction": stats([r["final_distance_fraction"] for r in runs]),
                "frequency_hz": stats([r["frequency_hz"] for r in runs]),
                "evaluations": stats([r["evaluations"] for r in runs]),
                "wall_seconds": stats([r["wall_seconds"] for r in runs]),
                "success": int(sum(r["success"] for r in runs)),
                "seeds": len(runs),
            }
        for arm in arms[1:]:
            per_arm[arm]["p_vs_" + arms[0]] = _p_values(per_arm[arms[0]]["runs"], per_arm[arm]["runs"])
        out["scenes"][scene] = per_arm
    return json_safe(out)


def _cell(s: dict, digits: int) -> str:
    if not s["n"]:
        return "-"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}"


def _p(x) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.2g}"


def markdown(results: dict) -> str:
    """The table of ``results`` (:func:`collect`) as markdown."""
    st = results["settings"]
    arms = st["arms"]
    cmd = (
        f"python scripts/compare_optimizers.py --scenes {' '.join(st['scenes'])} --arms {' '.join(arms)} --seeds "
        f"{' '.join(str(k) for k in st['seeds'])} --evaluations {st['evaluations']} --episode-seconds "
        f"{st['episode_seconds']:g} --step-multiple {st['step_multiple']} --subpop-size {st.get('subpop_size')}"
    )
    v = results.get("versions", {})
    run_seconds = sum(r["wall_seconds"] for a in results["scenes"].values() for arm in a.values() for r in arm["runs"])
    head = (
        f"`{cmd}` (warp_animats {v.get('warp_animats', '?')}, Warp {v.get('warp', '?')}; "
        f"the runs' wall times sum to {run_seconds / 60:.0f} min)"
    )
    episode = f"{st['episode_seconds']:g}-s episodes" if st["episode_seconds"] else "the scenes' episodes"
    lines = [
        head,
        "",
        f"Budget: {st['evaluations']} evaluations per run, {episode}, "
        f"step multiple {st['step_multiple']}, ESP subpopulations of {st.get('subpop_size')}, seeds "
        f"{', '.join(str(s) for s in st['seeds'])}; fitness = summed "
        f"distance to the light of the best network (m, lower is better); success = final distance below "
        f"{SUCCESS_FRACTION:g} of the start; f = tail-beat frequency of the best network's swim. Means ± std over "
        f"the seeds; p: exact two-sided tests against `{arms[0]}` (Mann-Whitney U; Fisher for success).",
        "",
        "Arms: " + "; ".join(f"`{a}`: {ARMS[a].description}" for a in arms) + ".",
        "",
        "| scene | arm | evaluations | fitness | p | final distance (of start) | success | p | f (Hz) | wall s / run |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scene, per_arm in results["scenes"].items():
        for arm in arms:
            r = per_arm[arm]
            p = r.get("p_vs_" + arms[0], {})
            ev = r["evaluations"]
            evs = f"{ev['min']:.0f}" if ev["min"] == ev["max"] else f"{ev['min']:.0f}-{ev['max']:.0f}"
            lines.append(
                f"| {scene} | `{arm}` | {evs} | {_cell(r['fitness'], 1)} | {_p(p.get('fitness'))} | "
                f"{_cell(r['final_distance_fraction'], 2)} | {r['success']}/{r['seeds']} | {_p(p.get('success'))} | "
                f"{_cell(r['frequency_hz'], 1)} | {r['wall_seconds']['mean']:.0f} |"
            )
    lines += ["", "Per seed (fitness):", ""]
    for scene, per_arm in results["scenes"].items():
        for arm in arms:
            vals = ", ".join(f"{x['fitness']:.1f}" for x in per_arm[arm]["runs"])
            lines.append(f"- {scene} `{arm}`: {vals}")
    return "\n".join(lines) + "\n"


def figure(results: dict, path: Path) -> None:
    """Best fitness so far against evaluations, per scene, one line per arm (median over seeds, band min-max)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..figures import save_png

    scenes = list(results["scenes"])
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 3.4), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        for arm in results["settings"]["arms"]:
            curves = [np.asarray(r["curve"], dtype=float) for r in results["scenes"][scene][arm]["runs"]]
            grid = np.linspace(max(c[0, 0] for c in curves), min(c[-1, 0] for c in curves), 200)
            ys = np.array([np.interp(grid, c[:, 0], c[:, 1]) for c in curves])
            (line,) = ax.plot(grid, np.median(ys, axis=0), label=arm)
            ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.15)
        ax.set_title(scene)
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best fitness so far (m, summed distance)")
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    from ..cli import _Parser, positive_int

    p = _Parser(
        prog="compare_optimizers.py",
        description="Evolve the swimmers with several optimizers at equal evaluations and write the table "
        "(results.json, report.md, fitness_curves.png in --docs).",
    )
    p.add_argument(
        "--scenes",
        nargs="+",
        default=["plate_fish", "plate_fish_direct", "frog"],
        help="scene names or .toml paths (default: plate_fish plate_fish_direct frog)",
    )
    p.add_argument(
        "--arms",
        nargs="+",
        default=["esp", "esp_fixed", "cma"],
        help=f"arms, the first the reference of the tests (default: esp esp_fixed cma; all: {' '.join(ARMS)})",
    )
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="seeds (default: 0 1 2 3 4)")
    p.add_argument("--evaluations", type=positive_int, default=1000, help="evaluations per run (default: 1000)")
    p.add_argument("--episode-seconds", type=float, default=5.0, help="episode length, s (default: 5; 0: the scene's)")
    p.add_argument(
        "--step-multiple",
        type=positive_int,
        default=1,
        help="physics step = the scene's dt times this (default: 1, the scene's own step, as the reproduction's)",
    )
    p.add_argument(
        "--subpop-size",
        type=positive_int,
        default=10,
        help="neurons per subpopulation of the ESP arms (default: 10, the reproduction's CPU budget; the paper's "
        "frog has 500)",
    )
    p.add_argument(
        "--jobs", type=positive_int, default=2, help="runs at a time, one process each; 1: in this process (default: 2)"
    )
    p.add_argument("--device", default="cpu", help="Warp device (default: cpu)")
    p.add_argument("--out", type=Path, default=Path("runs/optimizers"), help="run folders (default: runs/optimizers)")
    p.add_argument("--docs", type=Path, default=None, help="write results.json, report.md and the figure here")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if len(set(args.arms)) != len(args.arms):
        return _fail("--arms: an arm is named twice")
    if len(set(args.seeds)) != len(args.seeds):
        return _fail("--seeds: a seed is named twice")
    if not (args.episode_seconds >= 0.0 and math.isfinite(args.episode_seconds)):
        return _fail(f"--episode-seconds must be >= 0, got {args.episode_seconds}")
    from ..scene import SceneError

    tasks = []  # arm by arm, so that a stopped command leaves whole arms
    try:
        for arm in args.arms:
            for scene in args.scenes:
                for seed in args.seeds:
                    cfg = arm_config(
                        arm,
                        scene,
                        seed,
                        evaluations=args.evaluations,
                        episode_seconds=args.episode_seconds or None,
                        step_multiple=args.step_multiple,
                        subpop_size=args.subpop_size,
                        device=args.device,
                    )
                    tasks.append((str(args.out / scene / arm / f"seed{seed}"), cfg.to_dict()))
    except (ValueError, SceneError) as e:
        return _fail(str(e))
    if args.docs is not None and not args.docs.parent.is_dir():
        return _fail(f"--docs {args.docs}: folder {args.docs.parent} does not exist (create it first)")
    t0 = time.perf_counter()

    def report(k: int, folder: str, action: str, seconds: float) -> None:
        s = json.loads((Path(folder) / "summary.json").read_text())
        print(
            f"[{k}/{len(tasks)}] {folder}: {action} in {seconds:.0f} s; fitness {s['best_fitness']:.1f}, "
            f"final distance {100 * s['final_distance_fraction']:.0f} % of the start",
            flush=True,
        )

    if args.jobs == 1:  # in this process
        for k, task in enumerate(tasks, 1):
            try:
                report(k, task[0], *run_one(*task))
            except ValueError as e:
                return _fail(str(e))
    else:
        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [(t, pool.submit(run_one, *t)) for t in tasks]
            for k, ((folder, _), fut) in enumerate(futures, 1):
                try:
                    report(k, folder, *fut.result())
                except ValueError as e:
                    for _, other in futures:
                        other.cancel()
                    return _fail(str(e))
    settings = {
        "scenes": args.scenes,
        "arms": args.arms,
        "seeds": args.seeds,
        "evaluations": args.evaluations,
        "episode_seconds": args.episode_seconds,
        "step_multiple": args.step_multiple,
        "subpop_size": args.subpop_size,
        "out": args.out,
    }
    results = {"kind": "compare_optimizers", **collect(settings)}
    results["command_seconds"] = round(time.perf_counter() - t0, 1)
    from ..run import versions

    results["versions"] = versions()
    text = markdown(results)
    print(text)
    if args.docs is not None:
        args.docs.mkdir(exist_ok=True)
        (args.docs / "results.json").write_text(json.dumps(json_safe(results), separators=(",", ":")))
        (args.docs / "report.md").write_text(text)
        figure(results, args.docs / "fitness_curves.png")
    return 0


def _fail(message: str) -> int:
    print(f"compare_optimizers.py: error: {message}", file=sys.stderr)
    return 2
