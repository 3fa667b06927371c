"""Evaluating a population in several processes, one model per process (Warp's CPU kernels run on one core).

Copies never interact, so splitting a batch over processes gives the same fitness bit for bit as one process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from dataclasses import dataclass

import numpy as np

from .network import NetworkShape
from .rollout import Evaluator, RolloutResult


def _init_warp_silently():
    """Initialises Warp with the native library's stderr muted: without a CUDA driver it prints a warning at
    initialisation, which the parent process has shown once already."""
    import warp as wp

    wp.config.quiet = True
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _worker(conn, scene, capacity: int, device: str | None):
    _init_warp_silently()
    try:
        ev = Evaluator(scene, capacity=capacity, device=device)
        conn.send(("ready", ev.build_seconds))
    except Exception as e:  # report, do not hang the parent
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    while True:
        msg = conn.recv()
        if msg is None:
            return
        genomes, shape, seed, heading, muscle_values = msg
        try:
            res = ev.evaluate(
                genomes, seed=seed, shape=NetworkShape(*shape), start_heading=heading, muscle_values=muscle_values
            )
            conn.send(("ok", res.fitness, res.failed, res.final_distance, res.env_steps))
        except Exception as e:
            conn.send(("error", f"{type(e).__name__}: {e}"))


@dataclass
class _Handle:
    process: mp.Process
    conn: object
    capacity: int


class ParallelEvaluator:
    """Splits each batch over ``workers`` processes; same interface as :meth:`Evaluator.evaluate` (no recording).

    Args:
        scene: The scene (sent to each worker).
        capacity: Largest batch.
        workers: Number of processes (>= 2; use :class:`Evaluator` for one).
        device: Warp device of the workers.
    """

    def __init__(self, scene, *, capacity: int, workers: int, device: str | None = None):
        if workers < 2:
            raise ValueError(f"workers must be >= 2 for a ParallelEvaluator, got {workers}")
        t0 = time.perf_counter()
        ctx = mp.get_context("spawn")
        share = [capacity // workers + (1 if k < capacity % workers else 0) for k in range(workers)]
        self.handles: list[_Handle] = []
        for cap in share:
            if cap == 0:
                continue
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, scene, cap, device), daemon=True)
            p.start()
            self.handles.append(_Handle(p, parent, cap))
        for h in self.handles:
            status, detail = h.conn.recv()
            if status != "ready":
                self.close()
                raise RuntimeError(f"evaluation worker failed to start: {detail}")
        self.capacity = capacity
        self.build_seconds = time.perf_counter() - t0

    def evaluate(
        self,
        genomes: np.ndarray,
        *,
        seed: int = 0,
        shape: NetworkShape | None = None,
        start_heading: np.ndarray | None = None,
        muscle_values: dict[str, np.ndarray] | None = None,
    ) -> RolloutResult:
        """Evaluates ``genomes`` [N, G] (N <= capacity), each worker a contiguous share (and its share of the
        optional ``start_heading`` [N], rad, and ``muscle_values``, each [N, muscles]; see ``Evaluator.evaluate``)."""
        t0 = time.perf_counter()
        g = np.asarray(genomes, dtype=np.float64)
        n = g.shape[0]
        if shape is None:
            raise ValueError("shape is required: the network shape of the genomes")
        if not 1 <= n <= self.capacity:
            raise ValueError(f"genomes holds {n} networks; this evaluator takes 1 to {self.capacity}")
        if start_heading is not None:
            start_heading = np.asarray(start_heading, dtype=np.float64)
            if start_heading.shape != (n,):
                raise ValueError(
                    f"start_heading must have shape ({n},), one angle per network, got {start_heading.shape}"
                )
        if muscle_values is not None:
            muscle_values = {k: np.asarray(v, dtype=np.float64) for k, v in muscle_values.items()}
            for k, v in muscle_values.items():
                if v.ndim != 2 or v.shape[0] != n:
                    raise ValueError(f"muscle_values[{k!r}] must have shape ({n}, muscles), got {v.shape}")
        bounds, start, used = [], 0, []
        for h in self.handles:
            stop = min(n, start + h.capacity)
            if stop > start:
                heading = None if start_heading is None else start_heading[start:stop]
                muscles = None if muscle_values is None else {k: v[start:stop] for k, v in muscle_values.items()}
                h.conn.send((g[start:stop], (shape.n_inputs, shape.n_hidden, shape.n_outputs), seed, heading, muscles))
                used.append(h)
                bounds.append((start, stop))
            start = stop
        fitness, failed, final = np.empty(n), np.zeros(n, bool), np.empty(n)
        steps = 0
        for h, (a, b) in zip(used, bounds):
            msg = h.conn.recv()
            if msg[0] != "ok":
                raise RuntimeError(f"evaluation worker failed: {msg[1]}")
            fitness[a:b], failed[a:b], final[a:b] = msg[1], msg[2], msg[3]
            steps += msg[4]
        return RolloutResult(fitness, failed, final, None, steps, time.perf_counter() - t0)

    def close(self) -> None:
        """Stops the workers."""
        for h in self.handles:
            try:
                h.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for h in self.handles:
            h.process.join(timeout=5)
            if h.process.is_alive():
                h.process.terminate()
        self.handles = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
