"""How the fish's distance-to-light curve D(t) depends on the physics time step (``scripts/timestep_study.py``).

Drives a scene open loop with a travelling wave of commands at a fixed control rate and prints, per time step dt,
the largest deviation of D(t) from a run at dt / 4 over the episode, relative to the start distance D(0), the
relative deviation of the fitness sum_t D(t) (both in percent), and the largest deviation of any hinge angle (which
D(t) can hide: a phase error of the stroke moves it little); with ``--phases`` the median (and largest) of each
over the wave started at that many phases, one batch; then per step whether the criterion holds (the largest D(t)
deviation, over the phases too, within ``CRITERION`` of D(0)). ``--limits-deg`` moves every hinge's hard limits:
where no stroke reaches them, what is left is the smooth part of the error (the impacts' part is first order).
Guarantees: every step's model is built (and its stability checked) before any runs, so a step too coarse for the
scene is refused, naming it, before anything is simulated.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

__all__ = ["CRITERION", "main"]

#: The rollout issue's accuracy criterion: D(t) within this fraction of D(0) of a run at a quarter of the step.
CRITERION = 0.01


def main(argv=None) -> int:
    from ..scene.spec import DRAG_INTEGRATIONS, IMPACT_MODES, JOINT_SOLVERS

    p = argparse.ArgumentParser(
        prog="timestep_study.py",
        description="How the fish's distance-to-light curve D(t) depends on the physics time step (the rollout "
        "issue's criterion).",
    )
    p.add_argument("--scene", default="plate_fish", help="scene (default: plate_fish)")
    p.add_argument(
        "--dts",
        type=float,
        nargs="+",
        default=[0.005, 0.0025, 0.00125, 0.000625, 0.0003125, 0.00015625],
        help="time steps to compare, s (each should be 4x the next for the dt/4 comparison)",
    )
    p.add_argument("--control-dt", type=float, default=0.02, help="control period, s (default: 0.02)")
    p.add_argument("--seconds", type=float, default=10.0, help="episode length, s")
    p.add_argument("--amplitude", type=float, default=0.3, help="wave amplitude of the commands s (default 0.3)")
    p.add_argument("--frequency", type=float, default=1.5, help="wave frequency, Hz (default 1.5)")
    p.add_argument("--lag", type=float, default=1.0, help="phase lag between successive outputs, rad")
    p.add_argument(
        "--phases",
        type=int,
        default=1,
        help="start the wave at this many phases, evenly spaced over a period, and report the median and the "
        "largest deviation over them (default 1: the wave as it is)",
    )
    p.add_argument("--iterations", type=int, default=None, help="joint iterations (default: the scene's)")
    p.add_argument(
        "--joint-solver",
        choices=JOINT_SOLVERS,
        default=None,
        help="hinge projection: gauss_seidel (passes: --iterations) or direct (default: the scene's)",
    )
    p.add_argument(
        "--drag-integration",
        choices=DRAG_INTEGRATIONS,
        default=None,
        help="the water's drag: explicit or implicit (default: the scene's)",
    )
    p.add_argument(
        "--impacts",
        choices=IMPACT_MODES,
        default=None,
        help="hard-limit impacts: step (at the step's end) or refined (the step taken again in substeps) "
        "(default: the scene's)",
    )
    p.add_argument(
        "--limits-deg",
        type=float,
        nargs=2,
        default=None,
        metavar=("LOWER", "UPPER"),
        help="every hinge's hard limits, degrees (default: the scene's); e.g. -150 150, where no stroke reaches them, "
        "separates the limits' impacts (first order) from the rest of the step's error",
    )
    p.add_argument(
        "--random-networks",
        type=int,
        default=0,
        help="also evaluate this many random closed-loop networks at every step (default 0: none)",
    )
    p.add_argument(
        "--genome-scale",
        type=float,
        default=3.0,
        help="standard deviation of the random networks' weights (default 3: mostly saturated outputs)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random networks (default 0)")
    args = p.parse_args(argv)
    if args.phases < 1:
        p.error(f"--phases must be 1 or more, got {args.phases}")
    if args.random_networks < 0:
        p.error(f"--random-networks must be 0 or more, got {args.random_networks}")
    if not (np.isfinite(args.genome_scale) and args.genome_scale > 0.0):
        p.error(f"--genome-scale must be a positive number, got {args.genome_scale}")

    import warp as wp

    wp.config.quiet = True
    from warp_animats.rollout import Evaluator
    from warp_animats.scene import SceneError, load_scene

    try:
        base = load_scene(args.scene)
    except (SceneError, ValueError) as err:
        p.error(f"--scene: {err}")
    if args.limits_deg is not None:
        lo, hi = args.limits_deg
        if not (-180.0 <= lo < hi <= 180.0):
            p.error(f"--limits-deg: give LOWER < UPPER within [-180, 180] degrees, got {lo:g} {hi:g}")
        if base.drives:
            p.error(
                f"--limits-deg: scene '{base.name}' drives its hinges to targets that span their limits, so moving "
                "the limits would change the drive too; use it with a muscle-driven scene"
            )
        base = dataclasses.replace(base, joints=tuple(dataclasses.replace(j, limits_deg=(lo, hi)) for j in base.joints))
    if args.impacts is not None:
        base = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, impacts=args.impacts))
    no = base.n_outputs

    phase = 2.0 * np.pi * np.arange(args.phases)[:, None] / args.phases  # [P, 1]
    lags = np.arange(no)[None, :] * args.lag

    def wave(t):
        return 0.5 + args.amplitude * np.sin(2 * np.pi * args.frequency * t - lags + phase)

    # every step's model is built (and its stability checked) before any runs, so that a step too coarse for the
    # scene is refused without losing the others' results
    evaluators, batched = [], []
    for dt in args.dts:
        if not dt > 0.0:
            p.error(f"--dts: every time step must be positive, got {dt!r}")
        sub = max(1, round(args.control_dt / dt))
        sim = dataclasses.replace(base.simulation, dt=dt, substeps=sub, episode_seconds=args.seconds)
        if args.iterations is not None:
            sim = dataclasses.replace(sim, joint_iterations=args.iterations)
        if args.joint_solver is not None:
            sim = dataclasses.replace(sim, joint_solver=args.joint_solver)
        water = base.water
        if args.drag_integration is not None and water is not None:
            water = dataclasses.replace(water, drag_integration=args.drag_integration)
        try:
            scene = dataclasses.replace(base, simulation=sim, water=water)
            evaluators.append((dt, sub, Evaluator(scene, capacity=args.phases, device="cpu")))
            if args.random_networks:
                batched.append((dt, Evaluator(scene, capacity=args.random_networks, device="cpu")))
        except ValueError as err:
            p.error(f"--dts {dt:g}: {err}; leave that step out")
    curves, angles = {}, {}
    print(
        f"{args.scene} ({base.simulation.joint_solver if args.joint_solver is None else args.joint_solver} hinge "
        f"projection, {base.water.drag_integration if args.drag_integration is None else args.drag_integration} "
        f"drag): open-loop wave a={args.amplitude}, f={args.frequency} Hz, lag={args.lag} rad; "
        f"control every {args.control_dt} s, {args.seconds} s"
        + (f"; median (largest) over {args.phases} phases" if args.phases > 1 else "")
        + (f"; every hinge's limits {args.limits_deg[0]:g} to {args.limits_deg[1]:g} deg" if args.limits_deg else "")
        + (f"; impacts {base.simulation.impacts}" if base.simulation.impacts != "step" else "")
    )
    print(
        f"{'dt (s)':>10} {'substeps':>8} {'fitness':>10} {'final D (m)':>12} {'max |dD|/D(0) % vs dt/4':>24} "
        f"{'|dF|/F % vs dt/4':>17} {'max |dtheta| (deg)':>19}"
    )
    rows, verdicts = [], []
    everyone = list(range(args.phases))
    for dt, sub, ev in evaluators:
        res = ev.evaluate_open_loop(wave, count=args.phases, record=everyone)
        curves[dt] = res.recording.distance.astype(np.float64)  # [T, P]
        angles[dt] = np.degrees(res.recording.hinge_q.astype(np.float64))  # [T, P, H]
        rows.append((dt, sub, np.median(res.fitness), np.median(res.final_distance)))
    for dt, sub, fit, final in rows:
        q = next((q for q in curves if abs(q - dt / 4) < 1e-6 * dt), None)
        cells = ["-", "-", "-"]
        if q is not None:
            ref = curves[q]
            per_phase = (
                np.max(np.abs(curves[dt] - ref), axis=0) / ref[0],
                np.abs(curves[dt].sum(axis=0) - ref.sum(axis=0)) / ref.sum(axis=0),
                np.max(np.abs(angles[dt] - angles[q]), axis=(0, 2)),
            )
            cells = [_summary(100.0 * v, args.phases) for v in per_phase[:2]] + [_summary(per_phase[2], args.phases)]
            worst = float(np.max(per_phase[0]))
            verdicts.append(f"dt {dt:g}: {'holds' if worst <= CRITERION else 'fails'} ({100.0 * worst:.3f} %)")
        print(f"{dt:>10.6g} {sub:>8d} {fit:>10.3f} {final:>12.4f} {cells[0]:>24} {cells[1]:>17} {cells[2]:>19}")
    if verdicts:
        print(f"criterion, max |dD| / D(0) <= {100.0 * CRITERION:g} % against dt / 4: " + "; ".join(verdicts))
    if args.random_networks:
        _random_networks(args, batched)
    return 0


def _summary(values: np.ndarray, phases: int) -> str:
    """One cell: the value, or with several phases the median and, in parentheses, the largest."""
    if phases == 1:
        return f"{values[0]:.4f}"
    return f"{np.median(values):.4f} ({np.max(values):.4f})"


def _random_networks(args, evaluators) -> None:
    """Seeded random closed-loop networks at every step: failures, and fitness deviations from the run at dt / 4."""
    shape = evaluators[0][1].shape
    rng = np.random.default_rng(args.seed)
    genomes = rng.normal(0.0, args.genome_scale, size=(args.random_networks, shape.genome_size))
    print(
        f"{args.random_networks} random networks (weights N(0, {args.genome_scale:g}), seed {args.seed}), closed loop"
    )
    print(f"{'dt (s)':>10} {'failed':>7} {'median |dF|/F % vs dt/4':>24} {'max |dF|/F % vs dt/4':>21}")
    fits = {}
    failed = {}
    for dt, ev in evaluators:
        res = ev.evaluate(genomes)
        fits[dt], failed[dt] = res.fitness, res.failed
    for dt in fits:
        ref = next((q for q in fits if abs(q - dt / 4) < 1e-6 * dt), None)
        med = big = "-"
        if ref is not None:
            ok = ~(failed[dt] | failed[ref])
            if ok.any():
                rel = np.abs(fits[dt][ok] - fits[ref][ok]) / fits[ref][ok]
                med, big = f"{100.0 * np.median(rel):.3f}", f"{100.0 * np.max(rel):.3f}"
        print(f"{dt:>10.6g} {int(failed[dt].sum()):>7d} {med:>24} {big:>21}")
