"""Benchmark of whole rollouts: env-steps per second of the full pipeline for populations of N networks.

For each population size N (default 1, 64, 256, 1024, 4096) it builds an ``Evaluator`` of N copies of the scene's
animat, evaluates N random genomes (uniform in [-1, 1]) over a short episode (``--episode-seconds``, default 1 s),
and prints:

* env-steps/s of the episode (physics steps of all copies / wall time of ``Evaluator.evaluate``), build time;
* memory: growth of the process's resident set over build + episode, its peak so far (``ru_maxrss``; sizes run in
  increasing order, so it is the peak of the largest N so far; workers report Linux ``VmHWM``), and on CUDA the
  memory pool's usage and high-water mark;
* time per part, each timed alone over ``--part-steps`` calls on the same model (synchronised between parts):
  water kernels, muscles and hinge torques, network + sensors (once per control step, shown per physics step),
  integrator, and the rest of a step (the twist for the forces, force terms, tracking the fitness once per
  control step); their sum is set against the measured episode.

``--processes P`` also evaluates each population over P worker processes (spawned; each builds an ``Evaluator``
of one chunk, ``--chunk`` networks, default 512, and evaluates the chunks it is handed: each chunk goes to whichever
worker is free, all starting together) and reports the combined env-steps/s: on the CPU each Warp kernel runs on
one core, so P processes use P cores.

If MuJoCo is installed (``pip install -e ".[bench]"``), the same fish is rolled out with ``mujoco.rollout`` on every
core for the same number of steps (see ``warp_animats/benchmarks/mujoco_fish.py``) and the ratio warp_animats /
MuJoCo is printed. The split and MuJoCo are timed ``--repeats`` rounds (default 3), interleaved, and each side's best
round is its figure: on a shared machine noise only ever slows a run, and interleaving exposes both sides to it alike.
For the same cores on both sides, give ``--processes`` and ``--mujoco-threads`` the same count.

Usage::

    python scripts/bench_rollout.py
    python scripts/bench_rollout.py --processes 2 --mujoco-threads 2 --sizes 1024 4096
    python scripts/bench_rollout.py --sizes 1024 4096 16384 --device cuda:0 --episode-seconds 2
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import os
import resource
import sys
import time

import numpy as np
import warp as wp

wp.config.quiet = True

from warp_animats.physics.backend import HostCall, Replay  # noqa: E402
from warp_animats.rollout import Evaluator  # noqa: E402
from warp_animats.scene import load_scene  # noqa: E402

MIB = 1024.0 * 1024.0


# ----------------------------------------------------------------------------------------------------------------------
# memory


def peak_rss() -> int:
    """The process's peak resident set size so far, bytes (``resource.getrusage`` ``ru_maxrss``)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak) if sys.platform == "darwin" else int(peak) * 1024  # bytes on macOS, KiB on Linux


def image_peak_rss() -> int:
    """Peak resident set size of this process image, bytes: Linux ``VmHWM`` (else :func:`peak_rss`).

    For spawned workers: Linux carries ``ru_maxrss`` over fork and exec, so a worker's ``ru_maxrss`` is at least
    the parent's size when it was started; ``VmHWM`` starts afresh with the new image.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return peak_rss()


def current_rss() -> int | None:
    """The process's resident set size now, bytes (Linux ``/proc/self/statm``; None elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def cuda_memory(device) -> dict:
    """Memory-pool usage now and its high-water mark (bytes) and the device's total memory, for a CUDA device."""
    if not device.is_cuda:
        return {}
    out = {"total": device.total_memory, "free": device.free_memory}
    if wp.is_mempool_enabled(device):
        out["pool_now"] = wp.get_mempool_used_mem_current(device)
        out["pool_high"] = wp.get_mempool_used_mem_high(device)
    return out


# ----------------------------------------------------------------------------------------------------------------------
# one population size in this process


@dataclasses.dataclass
class Parts:
    """Time of each part per physics step, s (network + sensors and tracking run once per control step)."""

    water: float
    muscles: float
    network: float
    integrator: float
    other: float

    @property
    def total(self) -> float:
        return self.water + self.muscles + self.network + self.integrator + self.other


@dataclasses.dataclass
class SizeResult:
    """Figures of one population size in one process."""

    n: int
    env_steps: int
    seconds: float
    build: float
    rss_growth: int | None
    peak: int
    parts: Parts | None
    failed: int
    cuda: dict

    @property
    def env_steps_per_second(self) -> float:
        return self.env_steps / self.seconds


def _seconds_per_call(fn, calls: int, device) -> float:
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / calls


def time_parts(ev: Evaluator, steps: int) -> Parts:
    """Times each part of the pipeline alone on ``ev``'s model, ``steps`` calls each (control-step parts: fewer).

    The physics parts are the recorded launches of the very step every rollout runs
    (``PhysicsStep.parts``), replayed (``physics.backend.Replay``, as the rollouts replay them) on the same input
    state every call, so each call does the same work. The implicit drag rewrites the step's wrenches in place, so
    the integrator's calls first put back the wrenches it started from (a copy of 24 bytes a body, counted in it).
    """
    w, d = ev.world, ev.device
    sim = ev.scene.simulation
    control_calls = max(2, steps // sim.substeps)
    parts = w.physics.parts(w.state, w.next_state, w.control, sim.dt)

    def replay(*names):
        return Replay([x for name in names for x in parts.get(name, [])]).run

    def recorded(launches):
        return Replay(launches).run

    forces = wp.clone(w.state.body_f)
    restore = [HostCall(wp.copy, w.state.body_f, forces)] if parts.get("implicit_drag") else []

    return Parts(
        water=_seconds_per_call(replay("water"), steps, d),
        muscles=_seconds_per_call(replay("muscles", "hinge_torques"), steps, d),
        network=_seconds_per_call(recorded(ev.sense_and_act(record=True)), control_calls, d) / sim.substeps,
        # with refined impacts their detection and, where a copy impacted, the substeps count as integration
        integrator=_seconds_per_call(
            Replay(restore + parts.get("implicit_drag", []) + parts["solver"] + parts.get("impacts", [])).run, steps, d
        ),
        other=_seconds_per_call(replay("impact_hold", "force_velocity", "force_terms"), steps, d)
        + _seconds_per_call(recorded(ev.track(record=True)), control_calls, d) / sim.substeps,
    )


def _warm(ev: Evaluator) -> None:
    """Runs two control steps untimed: loads every kernel, touches every array and, on CUDA, captures the graph
    (the first control step runs eagerly, the second captures), so no capture lands in the timed episode."""
    ev.reset()
    ev.control_step()
    ev.control_step()
    wp.synchronize_device(ev.device)


def run_size(scene, n: int, *, device, seed: int, part_steps: int) -> SizeResult:
    """Builds an evaluator of ``n`` copies, times one episode of ``n`` random genomes and, if asked, the parts."""
    gc.collect()
    rss0 = current_rss()
    ev = Evaluator(scene, capacity=n, device=device)
    _warm(ev)
    genomes = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, ev.shape.genome_size))
    res = ev.evaluate(genomes, seed=seed)
    rss1 = current_rss()
    parts = time_parts(ev, part_steps) if part_steps > 0 else None
    out = SizeResult(
        n=n,
        env_steps=res.env_steps,
        seconds=res.seconds,
        build=ev.build_seconds,
        rss_growth=None if rss0 is None or rss1 is None else rss1 - rss0,
        peak=peak_rss(),
        parts=parts,
        failed=res.failed_count,
        cuda=cuda_memory(ev.device),
    )
    del ev
    gc.collect()
    return out


# ----------------------------------------------------------------------------------------------------------------------
# several processes


def _worker(conn, scene_name: str, episode_seconds: float, device_name) -> None:
    """A worker process: per population size, builds an evaluator of the largest chunk, then evaluates the chunks
    it is handed (each chunk's random genomes from its own seed) until told that the size is done."""
    wp.init()
    scene = _scene(scene_name, episode_seconds)
    device = wp.get_device(device_name)
    warm = Evaluator(scene, capacity=1, device=device)
    warm.evaluate(np.zeros((1, warm.shape.genome_size)))
    del warm
    conn.send("started")
    while True:
        msg = conn.recv()
        if msg is None:
            break
        ev = Evaluator(scene, capacity=msg, device=device)
        _warm(ev)
        conn.send(("ready", ev.build_seconds))
        while (task := conn.recv()) is not None:  # (chunk index, size, seed)
            index, size, seed = task
            genomes = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(size, ev.shape.genome_size))
            res = ev.evaluate(genomes, seed=seed)
            conn.send((index, res.env_steps, res.seconds, image_peak_rss()))
        del ev
        gc.collect()
    conn.close()


@dataclasses.dataclass
class SplitResult:
    """Figures of one population size split over several processes."""

    n: int
    chunks: list
    env_steps: int
    seconds: float
    build: float
    worker_chunks: list
    worker_seconds: list
    worker_peak: list

    @property
    def env_steps_per_second(self) -> float:
        return self.env_steps / self.seconds


class WorkerPool:
    """``count`` spawned worker processes that evaluate a population together, chunk by chunk."""

    def __init__(self, count: int, scene_name: str, episode_seconds: float, device_name):
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        for _ in range(count):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, scene_name, episode_seconds, device_name), daemon=True)
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)
        for c in self.conns:
            if c.recv() != "started":
                raise RuntimeError("a worker process failed to start")

    def evaluate(self, n: int, seed: int, chunk: int = 0) -> SplitResult:
        """Evaluates ``n`` networks in chunks of at most ``chunk`` (0: one share per worker, as even as possible),
        each handed to whichever worker is free (as ``mujoco.rollout``'s threads take their rollouts)."""
        count = max(len(self.conns), -(-n // chunk)) if chunk > 0 else len(self.conns)
        sizes = [len(a) for a in np.array_split(np.arange(n), count) if len(a) > 0]
        for c in self.conns:
            c.send(max(sizes))
        builds = [c.recv()[1] for c in self.conns]  # every worker has built and warmed up
        todo = list(enumerate(sizes))[::-1]
        done, busy = {}, {}
        per_worker = {c: [0, 0.0, 0] for c in self.conns}  # chunks, seconds, peak memory
        t0 = time.perf_counter()
        for c in self.conns:
            if todo:
                i, size = todo.pop()
                c.send((i, size, seed + 1000 * i))
                busy[c] = i
        while busy:
            for c in mp_connection.wait(list(busy)):
                index, steps, secs, peak = c.recv()
                done[index] = steps
                stats = per_worker[c]
                stats[0], stats[1], stats[2] = stats[0] + 1, stats[1] + secs, max(stats[2], peak)
                del busy[c]
                if todo:
                    i, size = todo.pop()
                    c.send((i, size, seed + 1000 * i))
                    busy[c] = i
        seconds = time.perf_counter() - t0
        for c in self.conns:
            c.send(None)  # this size is done
        return SplitResult(
            n=n,
            chunks=sizes,
            env_steps=sum(done.values()),
            seconds=seconds,
            build=max(builds),
            worker_chunks=[per_worker[c][0] for c in self.conns],
            worker_seconds=[per_worker[c][1] for c in self.conns],
            worker_peak=[per_worker[c][2] for c in self.conns],
        )

    def close(self) -> None:
        for c in self.conns:
            try:
                c.send(None)
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()


# ----------------------------------------------------------------------------------------------------------------------
# printing


def _scene(name: str, episode_seconds: float):
    scene = load_scene(name)
    return dataclasses.replace(scene, simulation=dataclasses.replace(scene.simulation, episode_seconds=episode_seconds))


def _mib(x) -> str:
    return "n/a" if x is None else f"{x / MIB:.1f}"


def _print_single(results: list[SizeResult]) -> None:
    head = (
        f"{'N':>6} {'build s':>8} {'episode s':>10} {'env-steps/s':>12} {'failed':>7} "
        f"{'RSS growth MiB':>15} {'peak RSS MiB':>13}"
    )
    print(head)
    print("-" * len(head))
    for r in results:
        print(
            f"{r.n:>6} {r.build:>8.2f} {r.seconds:>10.3f} {r.env_steps_per_second:>12,.0f} {r.failed:>7} "
            f"{_mib(r.rss_growth):>15} {_mib(r.peak):>13}"
        )
    cuda = [r for r in results if r.cuda]
    if cuda:
        print()
        print(f"{'N':>6} {'pool now MiB':>13} {'pool high MiB':>14} {'free MiB':>10} {'total MiB':>10}")
        for r in cuda:
            c = r.cuda
            print(
                f"{r.n:>6} {_mib(c.get('pool_now')):>13} {_mib(c.get('pool_high')):>14} {_mib(c['free']):>10} "
                f"{_mib(c['total']):>10}"
            )


def _print_parts(results: list[SizeResult], substeps: int) -> None:
    rows = [r for r in results if r.parts is not None]
    if not rows:
        return
    print(
        "Time per physics step by part, ms (each part timed alone; network+sensors and tracking run once per "
        f"control step = {substeps} physics steps and are shown divided by {substeps}):"
    )
    head = (
        f"{'N':>6} {'water':>8} {'muscles':>8} {'net+sens':>9} {'integr':>8} {'other':>8} {'sum':>8} "
        f"{'episode':>8} {'water%':>7} {'integ%':>7} {'net%':>6}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        p = r.parts
        per_step = r.seconds / (r.env_steps / r.n)
        print(
            f"{r.n:>6} {p.water * 1e3:>8.3f} {p.muscles * 1e3:>8.3f} {p.network * 1e3:>9.3f} "
            f"{p.integrator * 1e3:>8.3f} {p.other * 1e3:>8.3f} {p.total * 1e3:>8.3f} {per_step * 1e3:>8.3f} "
            f"{100 * p.water / p.total:>6.1f}% {100 * p.integrator / p.total:>6.1f}% "
            f"{100 * p.network / p.total:>5.1f}%"
        )
    print(
        "  (other = the twist for the forces, force terms and fitness tracking; episode = measured wall time of "
        "evaluate per physics step)"
    )


def _print_split(single: list[SizeResult], split: list[SplitResult], processes: int) -> None:
    by_n = {r.n: r for r in single}
    head = (
        f"{'N':>6} {'chunks':>10} {'per worker':>11} {'build s':>8} {'wall s':>8} {'worker s':>12} "
        f"{'env-steps/s':>12} {'x 1 proc':>9} {'worker peak MiB':>16}"
    )
    print(head)
    print("-" * len(head))
    for r in split:
        one = by_n.get(r.n)
        speedup = f"{r.env_steps_per_second / one.env_steps_per_second:.2f}" if one else "n/a"
        chunks = f"{len(r.chunks)}x{max(r.chunks)}"
        print(
            f"{r.n:>6} {chunks:>10} {'+'.join(map(str, r.worker_chunks)):>11} {r.build:>8.2f} {r.seconds:>8.3f} "
            f"{'/'.join(f'{s:.2f}' for s in r.worker_seconds):>12} {r.env_steps_per_second:>12,.0f} "
            f"{speedup:>9} {'/'.join(f'{p / MIB:.0f}' for p in r.worker_peak):>16}"
        )


# ----------------------------------------------------------------------------------------------------------------------


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description="Env-steps per second of whole rollouts of N random networks, per part, and against MuJoCo.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--scene", default="plate_fish", help="scene name")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 256, 1024, 4096], help="population sizes N")
    parser.add_argument("--device", default=None, help="Warp device (None: Warp's default device)")
    parser.add_argument("--episode-seconds", type=float, default=1.0, help="episode length, s of simulated time")
    parser.add_argument(
        "--part-steps", type=int, default=40, help="physics steps per part timing (0: skip the per-part timing)"
    )
    parser.add_argument(
        "--processes", type=int, default=1, help="also evaluate each population split over this many processes"
    )
    parser.add_argument(
        "--chunk", type=int, default=512,
        help="networks per chunk of the split, each chunk to whichever process is free (0: one share per process)",
    )
    parser.add_argument(
        "--repeats", type=int, default=3, help="interleaved rounds of the split and MuJoCo timings (best reported)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the random genomes")
    parser.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo comparison")
    parser.add_argument("--mujoco-threads", type=int, default=None, help="MuJoCo rollout threads (None: every core)")
    parser.add_argument("--mujoco-chunk", type=int, default=512, help="MuJoCo rollouts per mujoco.rollout call")
    args = parser.parse_args(argv)
    if min(args.sizes) < 1 or args.episode_seconds <= 0 or args.processes < 1 or args.part_steps < 0:
        parser.error("--sizes and --processes must be positive, --episode-seconds > 0, --part-steps >= 0")
    if args.chunk < 0:
        parser.error(f"--chunk must be 0 (one share per process) or a positive number of networks, got {args.chunk}")
    if args.repeats < 1:
        parser.error(f"--repeats must be a positive integer (interleaved timing rounds), got {args.repeats}")

    wp.init()
    device = wp.get_device(args.device)
    scene = _scene(args.scene, args.episode_seconds)
    sim = scene.simulation
    steps = sim.control_steps * sim.substeps
    print(f"bench_rollout: scene '{scene.name}', device {device.alias} ({device.name}), Warp {wp.__version__}")
    print(
        f"episode {sim.control_steps * sim.control_dt:g} s = {sim.control_steps} control steps x {sim.substeps} "
        f"substeps of {sim.dt * 1e3:g} ms = {steps} physics steps; random genomes uniform in [-1, 1]; "
        f"{os.cpu_count()} CPU cores"
    )

    t0 = time.perf_counter()
    warm = Evaluator(scene, capacity=1, device=device)  # compiles or loads every kernel once
    warm.evaluate(np.zeros((1, warm.shape.genome_size)))
    del warm
    print(f"warm-up (kernel compile/load): {time.perf_counter() - t0:.2f} s")
    print()

    single = []
    for n in args.sizes:
        single.append(run_size(scene, n, device=device, seed=args.seed, part_steps=args.part_steps))
        print(f"  done: N = {n} ({single[-1].env_steps_per_second:,.0f} env-steps/s)", flush=True)
    print()
    print("One process:")
    _print_single(single)
    print()
    _print_parts(single, sim.substeps)

    # the split and MuJoCo timings, interleaved round by round on the same cores: a shared machine's noise only
    # slows a run, so each side's best round is its figure (and the spread is printed)
    from warp_animats.benchmarks import mujoco_fish  # here, not at the top: the spawned workers need no MuJoCo

    ok, why = mujoco_fish.available()
    use_mj = ok and not args.no_mujoco
    if args.processes > 1 or use_mj:
        print()
        pool = mj = None
        try:
            if args.processes > 1:
                t0 = time.perf_counter()
                pool = WorkerPool(args.processes, args.scene, args.episode_seconds, args.device)
                print(f"{args.processes} worker processes started (spawn) in {time.perf_counter() - t0:.1f} s")
            if use_mj:
                mj = mujoco_fish.MujocoBench(scene, threads=args.mujoco_threads, chunk=args.mujoco_chunk)
                mj.prepare(steps)
                mj.run(min(8, max(args.sizes)), steps)  # warm-up: starts the pool's threads, touches the buffers
            rounds = {n: ([], []) for n in args.sizes}
            for n in args.sizes:
                for _ in range(args.repeats):
                    if pool is not None:
                        rounds[n][0].append(pool.evaluate(n, args.seed, args.chunk))
                    if mj is not None:
                        rounds[n][1].append(mj.run(n, steps))
                print(f"  done: N = {n}, {args.repeats} rounds", flush=True)
        finally:
            if pool is not None:
                pool.close()
            if mj is not None:
                mj.close()
        split = [max(rounds[n][0], key=lambda r: r.env_steps_per_second) for n in args.sizes] if pool else []
        mujoco_results = {n: min(rounds[n][1], key=lambda m: m.seconds) for n in args.sizes} if mj else {}
        mj_threads = mj.threads if mj else None
        print(f"(each side's best of {args.repeats} interleaved rounds; env-steps/s of the rounds in brackets)")
    else:
        split, mujoco_results, mj_threads, rounds = [], {}, None, {}
    if split:
        print()
        print(f"Population over {args.processes} processes in chunks (wall = from 'go' to the last result):")
        _print_split(single, split, args.processes)
        for n in args.sizes:
            print(f"  N = {n}: [{', '.join(f'{r.env_steps_per_second:,.0f}' for r in rounds[n][0])}]")
    print()
    if args.no_mujoco:
        print("MuJoCo comparison skipped (--no-mujoco).")
    elif not ok:
        print(why)
    else:
        print(
            f"MuJoCo comparison ({why}, {mj_threads} rollout threads, {scene.simulation.dt * 1e3:g} ms steps, "
            f"inertia-box fluid model, implicitfast, {steps} steps from rest, travelling-wave torques):"
        )
        head = (
            f"{'N':>6} {'MuJoCo s':>9} {'MuJoCo env-steps/s':>19} {'warp env-steps/s':>17} {'warp/MuJoCo':>12}"
            + (f" {f'warp x{args.processes}/MuJoCo':>16}" if split else "")
            + f" {'root moved m':>13}"
        )
        print(head)
        print("-" * len(head))
        split_by_n = {r.n: r for r in split}
        for r in single:
            m = mujoco_results[r.n]
            line = (
                f"{r.n:>6} {m.seconds:>9.3f} {m.env_steps_per_second:>19,.0f} {r.env_steps_per_second:>17,.0f} "
                f"{r.env_steps_per_second / m.env_steps_per_second:>12.2f}"
            )
            if split:
                line += f" {split_by_n[r.n].env_steps_per_second / m.env_steps_per_second:>16.2f}"
            line += f" {m.root_displacement:>13.3f}" + ("" if m.finite else "  NON-FINITE")
            print(line)
        for n in args.sizes:
            print(f"  N = {n}: [{', '.join(f'{m.env_steps_per_second:,.0f}' for m in rounds[n][1])}]")
        print(
            "  (MuJoCo replays precomputed torques with one closed-form drag per body; warp_animats runs the "
            "network, eyes, muscles and per-triangle water)"
        )

    print()
    print("Summary (env-steps/s):")
    for r in single:
        parts = []
        parts.append(f"warp 1 proc {r.env_steps_per_second:>10,.0f}")
        if split:
            s = {x.n: x for x in split}[r.n]
            parts.append(f"warp {args.processes} procs {s.env_steps_per_second:>10,.0f}")
        if r.n in mujoco_results:
            m = mujoco_results[r.n]
            ratio = r.env_steps_per_second / m.env_steps_per_second
            text = f"MuJoCo {m.env_steps_per_second:>10,.0f} ({mj_threads} threads; warp 1 proc/MuJoCo {ratio:.2f}"
            if split:  # the same cores on both sides when processes == MuJoCo's threads
                text += f", warp {args.processes} procs/MuJoCo {s.env_steps_per_second / m.env_steps_per_second:.2f}"
            parts.append(text + ")")
        parts.append(f"build {r.build:.2f} s")
        if r.parts is not None:
            dominant = max(
                ("water", r.parts.water),
                ("muscles", r.parts.muscles),
                ("network+sensors", r.parts.network),
                ("integrator", r.parts.integrator),
                ("other", r.parts.other),
                key=lambda kv: kv[1],
            )
            parts.append(f"largest part {dominant[0]} ({100 * dominant[1] / r.parts.total:.0f}%)")
        print(f"  N = {r.n:>5}: " + ", ".join(parts))


if __name__ == "__main__":
    main()
