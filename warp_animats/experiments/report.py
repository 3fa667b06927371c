"""The markdown report of a reproduction, a pure function of its ``results.json``: :func:`report`.

Guarantees: the same results (and the same figure files beside them) give the same text, byte for byte; every
number in it is read from the results, formatted by :func:`fmt`.
"""

from __future__ import annotations

from pathlib import Path

from .budgets import EXPERIMENTS, FISH, ROOT, scene_source, shown_path
from .report_baselines import (
    diagnostics_section,
    fish_baseline_section,
    frog_baseline_report,
    scene_muscle_report,
    transfer_report,
)
from .stats import stats
from .tables import fmt, pm, table
from .verdicts import CLAIM1_AMPLITUDES, FROG_CRITERIA, FROG_KEYS, KINEMATICS_KEYS, OSC_KEYS, SWIM_KEYS

__all__ = [
    "FIGURES",
    "budget_section",
    "claim1_section",
    "claim2_section",
    "code_version_note",
    "experiment_section",
    "failed_evaluations",
    "figures_section",
    "kinematics_section",
    "muscle_gene_report",
    "report",
    "report_header",
]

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


KINEMATICS_LABELS = {
    "beat_frequency_hz": "{beat} frequency f (Hz)",
    "tip_amplitude_m": "tip excursion A, peak to peak (m)",
    "speed_m_s": "net speed U, swimming phase (m/s)",
    "strouhal": "Strouhal number St = f A / U",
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
    water = results.get("water")  # reports before 0.3.0 do not record it: the centroid rule
    rules = "" if not water else "; water drag rule " + ", ".join(
        f"`{w['drag_rule']}` ({e}: "
        + ("" if "drag_integration" not in w else f"{w['drag_integration']} drag, ")  # recorded from 0.4.0
        + ("" if "added_mass" not in w else f"added mass {w['added_mass']:g}, ")  # recorded from 0.3.0's last
        + f"mesh_segments {w['mesh_segments']}, ellipsoid_subdivisions {w['ellipsoid_subdivisions']}, "
        + ("" if "joint_solver" not in w else f"{w['joint_solver']} hinge projection, ")
        + f"dt {1e3 * w['dt']:g} ms)"
        for e, w in water.items()
    )
    return (
        f"Generated by `{results['command']}` with warp_animats {results['versions']['warp_animats']} (scale "
        f"`{s['scale']}`, device `{s['device']}`, {s['workers']} worker process(es) per run, seeds "
        f"{', '.join(map(str, s['seeds']))}{rules}) on {results['finished']}; every number below comes from "
        f"`{s['docs']}/results.json` of that command."
    )


def failed_evaluations(runs_e: list) -> str:
    """Failed evaluations over an experiment's runs, with their share of all its evaluations: "27 (0.36 %)"."""
    failed = sum(r["summary"]["failed_copies"] for r in runs_e)
    total = sum(r["summary"]["evaluations"] for r in runs_e)
    return f"{failed} ({100 * failed / total:.2g} %)" if total else ""


#: The physics step of every shipped scene before 0.4.0, s (reports of those versions may not record theirs).
SCENE_DT_BEFORE_0_4 = 0.000625


def recorded_dt(results: dict, experiment: str) -> float:
    """The physics step an experiment ran at, s: as its results recorded it (from 0.3.0's last reports), else the
    scenes' step of the versions before 0.4.0 times the budget's step multiple."""
    water = (results.get("water") or {}).get(experiment)
    if water and "dt" in water:
        return float(water["dt"])
    return SCENE_DT_BEFORE_0_4 * int(results["settings"]["budget"][experiment].get("step_multiple", 1))


def budget_section(results: dict) -> list[str]:
    """The budget table of every experiment and the paragraph on failed evaluations and measures."""
    s, runs = results["settings"], results["runs"]
    L = ["### Budget", ""]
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
                f"{recorded_dt(results, e) * 1e3:g}",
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
    return L


def experiment_section(results: dict, e: str) -> list[str]:
    """The measures of experiment ``e``'s best network of each seed (and its evolved muscle parameters)."""
    s, runs, agg = results["settings"], results["runs"], results["aggregate"]
    L = []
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
    L += kinematics_section(results, e)
    L += muscle_gene_report(e, runs[e], s)
    return L


def kinematics_section(results: dict, e: str) -> list[str]:
    """The tail-beat (stroke) frequency, tip amplitude, speed and Strouhal number of experiment ``e``'s best
    networks; nothing when its results hold no kinematics (reports made before warp_animats measured them)."""
    runs_e, agg = results["runs"][e], results["aggregate"][e]
    if "kinematics" not in agg or not all("kinematics" in r["measures"] for r in runs_e):
        return []
    beat = "tail-beat" if e in FISH else "stroke"
    rows = [
        [
            KINEMATICS_LABELS[k].format(beat=beat),
            pm(agg["kinematics"][k]),
            fmt(agg["kinematics"][k]["min"]),
            fmt(agg["kinematics"][k]["max"]),
            per_seed(runs_e, lambda r, k=k: r["measures"]["kinematics"][k]),
        ]
        for k in KINEMATICS_KEYS
    ]
    tips = sorted(
        {(r["measures"]["kinematics"]["tip_body"], tuple(r["measures"]["kinematics"]["tip_point_m"])) for r in runs_e}
    )
    where = "; ".join(f"`{b}` at ({', '.join(fmt(x) for x in p)}) m" for b, p in tips)
    seeds = ", ".join(str(r["seed"]) for r in runs_e)
    return [
        f"Swim kinematics of the same networks (`warp_animats.analysis.swim_kinematics`; tip: {where} in its body's "
        "frame, the scene's `[analysis] tip_body` / `tip_point`):",
        "",
        *table(["kinematics", "mean ± std", "min", "max", f"per seed ({seeds})"], rows),
        "Over the swimming phase: f is the dominant frequency of the hinge angles (the tail beat, the frog's "
        "stroke), A twice the segmented amplitude of the tip's sideways excursion across the net swimming direction "
        "in the horizontal plane, U the tracked point's net displacement / the phase's duration; St is n/a for an "
        "animat that does not move. Cruising swimmers and flyers: St 0.2-0.4 (Taylor, Nudds & Thomas 2003).",
        "",
    ]


def claim1_section(ver: dict) -> list[str]:
    """Claim 1's ratios per amplitude with the tests beside the criterion; nothing without both fish."""
    L = []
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
    return L


def claim2_section(ver: dict) -> list[str]:
    """Claim 2's criteria per frog seed and the joint-range verdict; nothing without frog runs."""
    L = []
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
    return L


#: The figures a report lists, each where its file lies beside ``results.json``.
FIGURES = (
    ("fig13_plate_angles.png", "plate angles vs the start-light line, best muscle fish and best direct fish"),
    ("oscillation_amplitudes.png", "plate and hinge amplitudes per seed, muscle vs direct, with the waves"),
    ("fig16_frog_joints.png", "the best frog's four left-leg joint angles"),
    ("fig16_frog_joints_deepest.png", "the same for the frog whose legs fold furthest (if not the best)"),
    ("frog_joint_ranges.png", "the range each left-leg joint sweeps, per frog seed"),
    ("fitness_curves.png", "best fitness so far per generation over seeds, with the baselines"),
)


def figures_section(s: dict) -> list[str]:
    """The list of the figure files beside ``results.json`` (settings ``s``), those that exist."""
    L = ["### Figures (in `" + s["docs"] + "`)", ""]
    docs = ROOT / s["docs"] if not Path(s["docs"]).is_absolute() else Path(s["docs"])
    L += [f"- `{name}`: {text}." for name, text in FIGURES if (docs / name).is_file()]
    L.append("")
    return L


def report(results: dict) -> str:
    """The markdown report of ``results`` (a ``results.json`` of :func:`warp_animats.experiments.reproduce.main`)."""
    s = results["settings"]
    agg, base, ver = results["aggregate"], results["baselines"], results["verdicts"]
    L = [report_header(results), "", *code_version_note(results)]
    L += budget_section(results)
    for e in s["experiments"]:
        if e in agg:
            L += experiment_section(results, e)
    L += claim1_section(ver)
    L += fish_baseline_section(results)
    if "frog" in agg and "frog" in base:
        L += frog_baseline_report(agg["frog"], base["frog"], ver.get("frog_vs_baselines"), len(results["runs"]["frog"]))
    L += claim2_section(ver)
    L += diagnostics_section(results)
    L += scene_muscle_report(results.get("scene_muscle_rerun", {}))
    L += transfer_report(results.get("timestep_transfer", {}))
    L += figures_section(s)
    return "\n".join(L)
