"""Batched rollouts: a whole population of networks swimming in one model, one copy of the animat per network.

Per control step: eyes -> network inputs -> recurrent network -> commands (muscle activations or joint targets).
Per physics substep: clear ``body_f`` -> water and muscle forces -> integrate -> swap states. After each control step
the distance ``D(t)`` from the animat's tracked point to the light is added to its fitness on the device, so
``fitness = sum_{t=1..T} D(t)`` (paper eq. 13; lower is better).

A copy whose state turns NaN, moves faster than ``max_speed`` or farther than ``max_distance`` from its start is
marked failed, frozen at its rest pose and gets fitness ``inf`` (ESP counts it as the worst); copies never interact,
so the others are unaffected bit for bit.

On CUDA devices one control step is captured as a CUDA graph and replayed; on the CPU its launches are recorded once
and replayed (``physics.backend.Replay``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import warp as wp

from .animat import Animat
from .kernels import controller as controller_kernels
from .kernels import rollout as rollout_kernels
from .muscles import eval_drive_targets
from .network import NetworkShape
from .physics import eval_hinge_angles
from .physics.backend import HostCall, Replay
from .recording import AnimatGeometry, Recording
from .scene import Scene
from .transforms import quat_multiply, quat_rotate


@dataclass
class RolloutResult:
    """Outcome of evaluating a batch of networks.

    Attributes:
        fitness: Summed distance to the light per network, shape [N], m (inf where the copy failed).
        failed: Whether each copy failed (NaN or out of range), shape [N].
        final_distance: Distance to the light at the end of the episode, shape [N], m (nan where failed).
        recording: Samples of the recorded copies, or None.
        env_steps: Physics steps of all copies simulated (N * steps per episode).
        seconds: Wall time of the episode, s.
    """

    fitness: np.ndarray
    failed: np.ndarray
    final_distance: np.ndarray
    recording: Recording | None
    env_steps: int
    seconds: float

    @property
    def failed_count(self) -> int:
        """Number of failed copies."""
        return int(self.failed.sum())


class Evaluator:
    """Evaluates batches of up to ``capacity`` networks on a scene; the model is built once and reused.

    Args:
        scene: The scene.
        capacity: Copies in the model (the largest batch).
        device: Warp device (default: Warp's default, CUDA if present).
        max_speed: Speed above which a copy fails, m/s.
        max_distance: Distance from the start beyond which a copy fails, m.
        use_graph: Capture a control step as a CUDA graph (CUDA only; None: when the device is CUDA).
    """

    def __init__(
        self,
        scene: Scene,
        *,
        capacity: int,
        device=None,
        max_speed: float = 50.0,
        max_distance: float = 50.0,
        use_graph: bool | None = None,
    ):
        if not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity must be a positive integer, got {capacity!r}")
        t0 = time.perf_counter()
        self.scene = scene
        self.capacity = int(capacity)
        self.animat = Animat(scene, copies=self.capacity, device=device)
        self.world = self.animat.world
        self.device = self.world.device
        self.shape = self.animat.shape
        self.max_speed = float(max_speed)
        self.max_distance = float(max_distance)
        self.use_graph = self.device.is_cuda if use_graph is None else bool(use_graph and self.device.is_cuda)
        self._graph = None
        self._graph_warm = False
        self._physics_recorded = None
        self._physics_replay = None
        self._control_replay = None  # on the CPU: one control step's launches, recorded (as a graph on CUDA)
        if self.world.water is None:
            raise ValueError(f"scene '{scene.name}' has no water: the rollout needs it (it also clears body_f)")
        try:
            self.world.check_step(scene.simulation.dt)
        except ValueError as err:
            raise ValueError(f"scene '{scene.name}': {err} (simulation.dt, joints.stiffness)") from None
        n, d = self.capacity, self.device
        w = self.world
        self._rest_q = wp.clone(w.state.body_q)
        self._start_q = wp.clone(w.state.body_q)  # one buffer: recorded launches and graphs keep its address
        self._alloc_network(self.shape)
        self.sensors = wp.zeros((n, self.shape.n_inputs), dtype=float, device=d)
        self.x = wp.zeros((n, self.shape.n_inputs), dtype=float, device=d)
        self.failed = wp.zeros(n, dtype=wp.int32, device=d)
        self.position = wp.zeros(n, dtype=wp.vec3, device=d)
        self.distance = wp.zeros(n, dtype=float, device=d)
        self.fitness = wp.zeros(n, dtype=float, device=d)
        start = self.animat.rest_tracked_point().astype(np.float32)
        self.start = wp.array(np.tile(start, (n, 1)), dtype=wp.vec3, device=d)
        self.track_body = -1 if scene.fitness_point == "com" else scene.body_index(scene.fitness_point)
        m = w.muscles
        self._muscle_scene_values = {  # the scene's values, restored when a batch brings none of its own
            "stiffness": m.muscle_stiffness.numpy().copy(),
            "damping": m.muscle_damping.numpy().copy(),
            "rest_length": np.tile(m.rest_length_host, self.capacity),
        }
        self._muscles_changed = False
        self._even = scene.simulation.substeps % 2 == 0
        self.build_seconds = time.perf_counter() - t0

    @property
    def geometry(self) -> AnimatGeometry:
        """Static description of the animat (for export and figures)."""
        return self.animat.geometry()

    @property
    def steps_per_episode(self) -> int:
        """Physics steps per episode."""
        return self.scene.simulation.control_steps * self.scene.simulation.substeps

    def _alloc_network(self, shape: NetworkShape):
        n, d = self.capacity, self.device
        self.net_shape = shape
        self.genome = wp.zeros((n, shape.genome_size), dtype=float, device=d)
        self.hidden = wp.zeros((n, shape.n_hidden), dtype=float, device=d)
        self.hidden_next = wp.zeros((n, shape.n_hidden), dtype=float, device=d)
        self._graph = None
        self._control_replay = None

    # -- one control step ------------------------------------------------------------------------------------------

    def sense_and_act(self, *, record: bool = False):
        """Eyes and joint angles -> network inputs -> one network step -> commands and drive targets of every copy
        (``record``: returns the launches, not run, for replay)."""
        w, a = self.world, self.animat
        launches = a.eval_eyes(w.state.body_q, record=record)
        angles = eval_hinge_angles(w.model, w.state.body_q, w.hinge_q, record=record)
        launches += [angles] if record and angles is not None else []
        launches += a.eval_inputs(self.sensors, self.x, record=record)
        s = self.net_shape
        network = wp.launch(
            controller_kernels.eval_network,
            dim=self.capacity,
            inputs=[self.genome, self.x, s.n_inputs, s.n_hidden, s.n_outputs],
            outputs=[self.hidden, self.hidden_next, w.control.command],
            device=self.device,
            record_cmd=record,
        )
        launches += [network] if record else []
        launches += eval_drive_targets(w.drives, w.control.command, w.control.hinge_target, record=record)
        return launches if record else None

    def _record_physics(self) -> list:
        """The world's physics step recorded once for each parity (state A -> B and B -> A).

        Replaying recorded launches skips the packing of ~20 arguments per launch, most of a CPU step at small N.
        """
        w = self.world
        dt = self.scene.simulation.dt
        return [
            w.physics.record(s_in, s_out, w.control, dt)
            for s_in, s_out in ((w.state, w.next_state), (w.next_state, w.state))
        ]

    def _physics_launches(self) -> list:
        """The recorded launches of one control step's physics substeps (ending in state A)."""
        w = self.world
        if self._physics_recorded is None:
            self._physics_recorded = self._record_physics()
        launches = [x for k in range(self.scene.simulation.substeps) for x in self._physics_recorded[k % 2]]
        if not self._even:  # the result is in the other buffer: copy it back, so every control step starts in A
            launches.append(HostCall(w.state.assign, w.next_state))
        return launches

    def _physics(self):
        if self._physics_replay is None:
            self._physics_replay = Replay(self._physics_launches())
        self._physics_replay.run()

    def track(self, *, accumulate: bool = True, record: bool = False):
        """Measures every copy's distance to the light (adding it to the fitness with ``accumulate``), marks copies
        that turned NaN, too fast or too far as failed and freezes them at their start pose (``record``: returns the
        launches, not run, for replay)."""
        w = self.world
        model = w.model
        tracking = wp.launch(
            rollout_kernels.eval_tracking,
            dim=self.capacity,
            inputs=[
                w.state.body_q,
                w.state.body_qd,
                model.body_com,
                model.body_mass,
                model.bodies_per_copy,
                self.track_body,
                self.animat.light,
                self.start,
                self.max_distance,
                self.max_speed,
                int(accumulate),
            ],
            outputs=[self.failed, self.position, self.distance, self.fitness],
            device=self.device,
            record_cmd=record,
        )
        freeze = wp.launch(
            rollout_kernels.freeze_failed,
            dim=model.body_count,
            inputs=[self.failed, model.bodies_per_copy, self._start_q],
            outputs=[w.state.body_q, w.state.body_qd],
            device=self.device,
            record_cmd=record,
        )
        return [tracking, freeze] if record else None

    def _control_step(self):
        self.sense_and_act()
        self._physics()
        self.track(accumulate=True)

    def _open_loop_step(self, command: np.ndarray):
        w = self.world
        w.set_commands(command)
        self._physics()
        self.track(accumulate=True)

    def control_step(self) -> None:
        """One control step of every copy: :meth:`sense_and_act`, the physics substeps, :meth:`track` (on CUDA the
        second call captures it as a graph and later calls replay it; on the CPU its launches are recorded once and
        replayed, ``physics.backend.Replay``: the same launches with the same arguments)."""
        if not self.use_graph and self.device.is_cpu:
            if self._control_replay is None:
                launches = self.sense_and_act(record=True) + self._physics_launches()
                self._control_replay = Replay(launches + self.track(accumulate=True, record=True))
            self._control_replay.run()
            return
        if not self.use_graph:
            self._control_step()
            return
        if self._graph is None and not self._graph_warm:
            # run once eagerly first: every kernel module is then loaded, which a capture cannot do
            self._control_step()
            self._graph_warm = True
            return
        if self._graph is None:
            # every module is loaded by the eager step before: a capture must not (re)load modules of the process
            with wp.ScopedCapture(device=self.device, force_module_load=False) as capture:
                self._control_step()
            self._graph = capture.graph
        wp.capture_launch(self._graph)

    # -- episodes --------------------------------------------------------------------------------------------------

    def reset(self, *, seed: int = 0, start_heading: np.ndarray | None = None) -> None:
        """Puts every copy at its start pose, at rest, with zero hidden state and fitness.

        Args:
            seed: Episode seed (recorded; the shipped scenes are deterministic).
            start_heading: Optional turn of each copy's start pose about the vertical through its tracked start
                point, rad, shape [<= capacity] (missing and None: the scene's rest pose).
        """
        w = self.world
        if start_heading is None:
            wp.copy(self._start_q, self._rest_q)
        else:
            self._start_q.assign(self._turned_rest_pose(start_heading))
        wp.copy(w.state.body_q, self._start_q)
        w.state.body_qd.zero_()
        wp.copy(w.next_state.body_q, self._start_q)
        w.next_state.body_qd.zero_()
        w.reset_history()
        self.hidden.zero_()
        self.hidden_next.zero_()
        self.failed.zero_()
        self.fitness.zero_()
        w.control.command.fill_(0.5)
        w.control.hold()  # at rest before t = 0: the first step's muscles and drives kick by half
        self.track(accumulate=False)

    def _turned_rest_pose(self, start_heading: np.ndarray) -> np.ndarray:
        """The rest pose of every copy turned by its heading about the vertical through the tracked start point."""
        a = np.zeros(self.capacity)
        h = np.asarray(start_heading, dtype=np.float64).reshape(-1)
        a[: h.size] = h
        nb = self.world.model.bodies_per_copy
        q = self._rest_q.numpy().astype(np.float64).reshape(self.capacity, nb, 7)
        pivot = self.animat.rest_tracked_point().astype(np.float64)
        turn = np.zeros((self.capacity, 1, 4))
        turn[:, 0, 2] = np.sin(0.5 * a)
        turn[:, 0, 3] = np.cos(0.5 * a)
        turn = np.broadcast_to(turn, q[..., 3:].shape)
        pos = pivot + quat_rotate(turn, q[..., :3] - pivot)
        rot = np.moveaxis(quat_multiply(np.moveaxis(turn, -1, 0), np.moveaxis(q[..., 3:], -1, 0)), 0, -1)
        return np.concatenate([pos, rot], axis=-1).reshape(-1, 7).astype(np.float32)

    def evaluate(
        self,
        genomes: np.ndarray,
        *,
        seed: int = 0,
        shape: NetworkShape | None = None,
        record: list[int] | np.ndarray | None = None,
        start_heading: np.ndarray | None = None,
        muscle_values: dict[str, np.ndarray] | None = None,
    ) -> RolloutResult:
        """Runs one episode for every network and returns their fitness.

        Args:
            genomes: Flat genomes, shape [N, G] with N <= capacity (layout of ``warp_animats.network``).
            seed: Episode seed. The scenes shipped are deterministic (fixed start and light), so equal seeds and
                genomes give equal fitness bit for bit; it is recorded with the results.
            shape: Network shape if it differs from the scene's (ESP may change the hidden units).
            record: Indices of networks whose rollouts are recorded per control step (None: nothing recorded, and
                no memory grows with N).
            start_heading: Optional start heading of each network's animat, rad, shape [N]: its rest pose turned
                about the vertical through the tracked start point (the start distance to the light is kept).
                Evaluating over varied starts makes evolution select swims that do not hang on one trajectory.
            muscle_values: Optional muscle parameters of each network's animat (evolved with it, see
                :mod:`warp_animats.muscle_genes`): ``{"stiffness" | "damping" | "rest_length_scale": values}``,
                values [N, muscles per animat] in the scene's muscle order; parameters not given keep the scene's
                values (None: the scene's muscles).

        Returns:
            The fitness per network and, if asked, the recording.
        """
        shape = shape or self.shape
        if shape.n_inputs != self.shape.n_inputs or shape.n_outputs != self.shape.n_outputs:
            raise ValueError(
                f"shape has {shape.n_inputs} inputs and {shape.n_outputs} outputs; scene '{self.scene.name}' needs "
                f"{self.shape.n_inputs} and {self.shape.n_outputs}"
            )
        g = np.asarray(genomes, dtype=np.float64)
        if g.ndim != 2 or g.shape[1] != shape.genome_size:
            raise ValueError(
                f"genomes must have shape [N, {shape.genome_size}] for a {shape.n_inputs}-"
                f"{shape.n_hidden}-{shape.n_outputs} network, got {g.shape}"
            )
        n = g.shape[0]
        if not 1 <= n <= self.capacity:
            raise ValueError(f"genomes holds {n} networks; this evaluator takes 1 to {self.capacity}")
        if shape != self.net_shape:
            self._alloc_network(shape)
        padded = np.zeros((self.capacity, shape.genome_size), dtype=np.float32)
        padded[:n] = g
        self.genome.assign(padded)
        rec = None if record is None else np.asarray(record, dtype=np.int64)
        if rec is not None and (rec.ndim != 1 or np.any(rec < 0) or np.any(rec >= n)):
            raise ValueError(f"record must list network indices in 0..{n - 1}, got {record!r}")
        if start_heading is not None:
            start_heading = np.asarray(start_heading, dtype=np.float64)
            if start_heading.shape != (n,):
                raise ValueError(
                    f"start_heading must have shape ({n},), one angle (rad) per network, got {start_heading.shape}"
                )
            if not np.all(np.isfinite(start_heading)):
                raise ValueError("start_heading must hold finite angles (rad), got NaN or inf")
        self._set_muscle_values(muscle_values, n)
        return self._episode(n, rec, seed, None, start_heading)

    def _set_muscle_values(self, values: dict[str, np.ndarray] | None, n: int) -> None:
        """Writes per-copy muscle parameters (copies past ``n`` and parameters not given: the scene's)."""
        if values is None and not self._muscles_changed:
            return
        m = self.world.muscles
        per = m.muscles_per_copy
        base = self._muscle_scene_values
        new = {k: v.reshape(self.capacity, per).copy() for k, v in base.items()}
        for name, v in (values or {}).items():
            if name not in ("stiffness", "damping", "rest_length_scale"):
                raise ValueError(
                    f"muscle_values: unknown parameter {name!r}; give stiffness, damping or rest_length_scale"
                )
            a = np.asarray(v, dtype=np.float64)
            if a.shape != (n, per):
                raise ValueError(
                    f"muscle_values[{name!r}] must have shape ({n}, {per}) (networks x muscles), got {a.shape}"
                )
            low_ok = a > 0.0 if name == "rest_length_scale" else a >= 0.0
            if not np.all(np.isfinite(a) & low_ok):
                bound = "positive" if name == "rest_length_scale" else "non-negative"
                raise ValueError(f"muscle_values[{name!r}] must be finite and {bound}")
            if name == "rest_length_scale":
                new["rest_length"][:n] *= a
            else:
                new[name][:n] = a
        m.muscle_stiffness.assign(new["stiffness"].ravel().astype(np.float32))
        m.muscle_damping.assign(new["damping"].ravel().astype(np.float32))
        m.muscle_rest_length.assign(new["rest_length"].ravel().astype(np.float32))
        self._muscles_changed = values is not None

    def evaluate_open_loop(
        self,
        command_fn,
        *,
        count: int = 1,
        seed: int = 0,
        record: list[int] | np.ndarray | None = None,
    ) -> RolloutResult:
        """Runs one episode of ``count`` copies driven by commands computed on the host, without a network.

        For baselines and tests (e.g. a travelling wave of muscle commands); it copies the commands to the device
        every control step, so it is not the fast path.

        Args:
            command_fn: ``command_fn(t) -> array [count, n_outputs]`` of commands in [0, 1] at time ``t`` (s).
            count: Number of copies driven (<= capacity); the others idle at ``s = 0.5``.
            seed: Recorded with the results.
            record: Indices of copies to record.
        """
        if not 1 <= count <= self.capacity:
            raise ValueError(f"count must be in 1..{self.capacity}, got {count!r}")
        rec = None if record is None else np.asarray(record, dtype=np.int64)
        if rec is not None and (rec.ndim != 1 or np.any(rec < 0) or np.any(rec >= count)):
            raise ValueError(f"record must list copy indices in 0..{count - 1}, got {record!r}")
        self._set_muscle_values(None, count)
        return self._episode(count, rec, seed, command_fn, None)

    def _episode(self, n, rec, seed, command_fn, start_heading) -> RolloutResult:
        t0 = time.perf_counter()
        self.reset(seed=seed, start_heading=start_heading)
        steps = self.scene.simulation.control_steps
        samples = _Sampler(self, rec, steps) if rec is not None else None
        if samples is not None:
            samples.take(0)
        no = self.shape.n_outputs
        for t in range(steps):
            if command_fn is None:
                self.control_step()
            else:
                cmd = np.full((self.capacity, no), 0.5, dtype=np.float32)
                cmd[:n] = np.asarray(command_fn(t * self.scene.simulation.control_dt), dtype=np.float32).reshape(n, no)
                self._open_loop_step(cmd)
            if samples is not None:
                samples.take(t + 1)
        fitness = self.fitness.numpy()[:n].astype(np.float64)
        failed = self.failed.numpy()[:n] != 0
        final = self.distance.numpy()[:n].astype(np.float64)
        fitness[failed] = np.inf
        final[failed] = np.nan
        seconds = time.perf_counter() - t0
        recording = samples.finish(fitness, seed) if samples is not None else None
        return RolloutResult(
            fitness=fitness,
            failed=failed,
            final_distance=final,
            recording=recording,
            env_steps=n * self.steps_per_episode,
            seconds=seconds,
        )


class _Sampler:
    """Copies the recorded copies' state to the host once per control step (only when recording)."""

    def __init__(self, ev: Evaluator, copies: np.ndarray, steps: int):
        self.ev, self.copies = ev, copies
        w = ev.world
        self.nb = w.model.bodies_per_copy
        self.nh = w.model.hinges_per_copy
        self.nm = w.muscles.muscles_per_copy
        self.no = ev.shape.n_outputs
        r, t = len(copies), steps + 1
        self.body_q = np.zeros((t, r, self.nb, 7))
        self.hinge_q = np.zeros((t, r, self.nh))
        self.command = np.zeros((t, r, self.no))
        self.muscle_length = np.zeros((t, r, self.nm))
        self.muscle_force = np.zeros((t, r, self.nm))
        self.sensors = np.zeros((t, r, ev.shape.n_inputs))
        self.position = np.zeros((t, r, 3))
        self.distance = np.zeros((t, r))

    def take(self, k: int):
        ev, c = self.ev, self.copies
        w = ev.world
        eval_hinge_angles(w.model, w.state.body_q, w.hinge_q)
        if k == 0:
            # the readings the first command will be computed from, and the muscles at rest
            ev.animat.eval_eyes(w.state.body_q)
            ev.animat.eval_inputs(ev.sensors, ev.x)
            w.eval_forces()
        self.body_q[k] = w.state.body_q.numpy().reshape(-1, self.nb, 7)[c]
        self.hinge_q[k] = w.hinge_q.numpy().reshape(-1, self.nh)[c] if self.nh else 0.0
        self.command[k] = w.control.command.numpy()[: ev.capacity * self.no].reshape(-1, self.no)[c]
        if self.nm:
            self.muscle_length[k] = w.muscles.muscle_length.numpy().reshape(-1, self.nm)[c]
            self.muscle_force[k] = w.muscles.muscle_force.numpy().reshape(-1, self.nm)[c]
        self.sensors[k] = ev.sensors.numpy()[c]
        self.position[k] = ev.position.numpy()[c]
        self.distance[k] = ev.distance.numpy()[c]

    def finish(self, fitness: np.ndarray, seed: int) -> Recording:
        ev = self.ev
        # the command sampled at k was applied during step k (it is computed at the start of the step): shift
        command = np.concatenate([self.command[1:], self.command[-1:]], axis=0)
        sim = ev.scene.simulation
        return Recording(
            copies=self.copies.copy(),
            time=np.arange(self.body_q.shape[0]) * sim.control_dt,
            body_q=self.body_q,
            hinge_q=self.hinge_q,
            command=command,
            muscle_length=self.muscle_length,
            muscle_force=self.muscle_force,
            sensors=self.sensors,
            position=self.position,
            distance=self.distance,
            fitness=fitness[self.copies],
            meta={"scene": ev.scene.name, "seed": int(seed), "dt": sim.dt, "substeps": sim.substeps},
        )
