"""``scripts/reproduce.py``: evolve, measure, compare with baselines, write ``results.json``, figures and report.

Guarantees: the report written (``report.md``, and between this scale's markers of ``--markdown``) is
:func:`warp_animats.experiments.report.report` of the ``results.json`` written beside it.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..jsonsafe import json_safe
from .baselines import baselines
from .budgets import FISH, build_parser, command_line, experiment_scene, resolve_settings, shown_path
from .diagnostics import knee_diagnostics, scene_muscle_rerun, timestep_transfer
from .figures import figure_amplitudes, figure_fitness, figure_frog_joints, figure_frog_ranges, figure_plate_angles
from .report import report
from .runs import analyse_runs, best_run, deepest_run, experiment_geometries, run_all
from .verdicts import aggregate, verdicts

__all__ = [
    "MARK_BEGIN",
    "MARK_END",
    "main",
    "splice",
]

MARK_BEGIN = "<!-- BEGIN reproduce.py {scale} -->"


MARK_END = "<!-- END reproduce.py {scale} -->"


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


def water_settings(scene) -> dict:
    """How an experiment's water acts and is stepped: its drag rule and integration, added-mass scale, mesh
    resolution, hinge projection and physics step (named in the report)."""
    sim = scene.simulation
    return {
        "drag_rule": scene.water.drag_rule,
        "drag_integration": scene.water.drag_integration,
        "added_mass": float(scene.water.added_mass),
        "mesh_segments": sim.mesh_segments,
        "ellipsoid_subdivisions": sim.ellipsoid_subdivisions,
        "joint_solver": sim.joint_solver,
        "dt": sim.dt,
    }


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
        "water": {e: water_settings(experiment_scene(e, settings)) for e in settings["experiments"]},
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
