"""Hard-limit impacts in refined steps (``SolverConfig.impacts = "refined"``, ``[simulation] impacts``).

Every copy whose step brought a hinge onto a hard limit from inside takes that step again from its start in
``SolverConfig.impact_substeps`` substeps ``h = dt / K``, with the kicks of a variable-step Verlet (forces scaled by
``(h_before + h) / 2h``; with implicit drag that length enters its velocity change): the impact's error is a step
``h``'s, first order still, ``K`` times smaller. Guarantees: a copy with no new impact in a step and none in the one
before gets the values of ``impacts = "step"`` bit for bit; a copy's result and muscle readings do not depend on the
other copies; one thread owns what it writes. Every kernel of a substep gives its threads the copies that impacted
(``copy_list``); on the CPU the substeps run only in steps where some copy did (a host check), launched over those
copies only (:class:`ListedReplay`), on CUDA every step. Force terms are called at every substep. Rationale and
measurements: ``docs/design/physics.md``, "Impacts in refined steps".
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..kernels import impacts as impact_kernels
from ..scene.spec import IMPACT_MODES
from .backend import Replay

__all__ = ["IMPACT_MODES", "ImpactSplit", "ListedReplay"]


class ImpactSplit:
    """The arrays of refined impacts for one model: which copies split their step, and the substeps' states.

    Args:
        model: The model (:class:`~warp_animats.physics.Model`).
        control: The control the physics steps read (its commands and targets are shared with the substeps'; the
            substeps keep their own zero-order hold).
        substeps: Substeps of a split step.
        muscles: The step's muscles (:class:`~warp_animats.muscles.MuscleArrays`, or None); the substeps evaluate
            them into their own readings, so that the step's readings stay those of the step.

    Attributes:
        copy_split: 1 where the copy's last step was split, int32 [copies] (written by every step).
        copy_list: The copies that split, in increasing order, then -1, int32 [copies] (:meth:`list_split`): the
            substeps' kernels give their threads these copies.
        copy_split_before: The same for the step before it, int32 [copies] (what the kick scaling reads).
        body_kick: Each body's kick length of the step being taken, s, float32 [B] (implicit drag).
        work: The two states the substeps run between.
        control: The substeps' control.
        muscles: The substeps' muscles (or None).
    """

    def __init__(self, model, control, *, substeps: int, muscles=None):
        self.model = model
        # the substeps' muscles: the same muscles reading into their own arrays
        self.muscles = None if muscles is None else dataclasses.replace(
            muscles,
            muscle_length=wp.zeros_like(muscles.muscle_length),
            muscle_velocity=wp.zeros_like(muscles.muscle_velocity),
            muscle_force=wp.zeros_like(muscles.muscle_force),
        )
        self.substeps = int(substeps)
        d = model.device
        self.copy_split = wp.zeros(model.copies, dtype=wp.int32, device=d)
        self.copy_split_before = wp.zeros(model.copies, dtype=wp.int32, device=d)
        self.copy_list = wp.full(model.copies, -1, dtype=wp.int32, device=d)
        self.body_kick = wp.zeros(model.body_count, dtype=float, device=d)
        self.work = (model.state(), model.state())
        hold = control.command_prev is not None
        self.control = type(control)(
            hinge_target=control.hinge_target,
            command=control.command,
            command_count=control.command_count,
            command_prev=wp.zeros_like(control.command_prev) if hold else None,
            hinge_target_prev=wp.zeros_like(control.hinge_target_prev) if hold else None,
        )

    def reset(self) -> None:
        """Forgets which copies split (a state set from outside: no step wrote it)."""
        self.copy_split.zero_()
        self.copy_split_before.zero_()

    def save_controls(self, control) -> None:
        """The zero-order hold the step starts from, for the substeps' first kick (before the step stores its own)."""
        if control.command_prev is not None:
            wp.copy(self.control.command_prev, control.command_prev)
            wp.copy(self.control.hinge_target_prev, control.hinge_target_prev)

    def scale(self, state, dt: float, step: float, *, record: bool, listed: bool = False):
        """The launch scaling ``state.body_f`` for a step of length ``step`` after the step that wrote ``state`` (with
        ``listed`` only the bodies of the copies in ``copy_list``)."""
        m = self.model
        return wp.launch(
            impact_kernels.scale_kick_masked if listed else impact_kernels.scale_kick,
            dim=m.body_count,
            inputs=[
                state.body_qd,
                state.body_qd_last,
                self.copy_split_before,
                m.body_mass,
                wp.vec3(*m.gravity),
                m.bodies_per_copy,
                self.substeps,
                float(dt),
                float(step),
                self.copy_list,
                m.bodies_per_copy,
            ],
            outputs=[state.body_f],
            device=m.device,
            record_cmd=record,
        )

    def kick_lengths(self, state, dt: float, step: float, *, record: bool, listed: bool = False):
        """The launch writing ``body_kick``, each body's kick length for a step of length ``step`` after the step
        that wrote ``state`` (the implicit drag's velocity change; with ``listed`` only the bodies of the copies in
        ``copy_list``)."""
        m = self.model
        return wp.launch(
            impact_kernels.eval_kick_lengths_masked if listed else impact_kernels.eval_kick_lengths,
            dim=m.body_count,
            inputs=[state.body_qd, state.body_qd_last, self.copy_split_before, m.bodies_per_copy, self.substeps,
                    float(dt), float(step), self.copy_list, m.bodies_per_copy],
            outputs=[self.body_kick],
            device=m.device,
            record_cmd=record,
        )

    def detect(self, state_in, state_out, *, record: bool):
        """The launch setting ``copy_split`` from the step ``state_in`` -> ``state_out``."""
        m = self.model
        return wp.launch(
            impact_kernels.eval_new_impacts,
            dim=m.copies,
            inputs=[
                state_in.body_q,
                state_out.body_q,
                m.hinge_parent,
                m.hinge_child,
                m.hinge_X_p,
                m.hinge_X_c,
                m.hinge_axis,
                m.hinge_lower,
                m.hinge_upper,
                m.hinge_limit_ke,
                m.hinges_per_copy,
            ],
            outputs=[self.copy_split],
            device=m.device,
            record_cmd=record,
        )

    def copy_back(self, src, dst, *, record: bool):
        """The launch writing the substeps' end state ``src`` over ``dst`` for the copies in ``copy_list``."""
        m = self.model
        return wp.launch(
            impact_kernels.copy_split_copies,
            dim=m.copies,
            inputs=[
                self.copy_list,
                src.body_q,
                src.body_qd,
                src.body_qd_prev,
                src.body_qd_last,
                src.hinge_multiplier,
                m.bodies_per_copy,
                m.hinges_per_copy,
            ],
            outputs=[dst.body_q, dst.body_qd, dst.body_qd_prev, dst.body_qd_last, dst.hinge_multiplier],
            device=m.device,
            record_cmd=record,
        )

    def store(self, *, record: bool):
        """The launch keeping ``copy_split`` for the next step's kick scaling."""
        m = self.model
        return wp.launch(
            impact_kernels.store_split,
            dim=m.copies,
            inputs=[self.copy_split],
            outputs=[self.copy_split_before],
            device=m.device,
            record_cmd=record,
        )

    def any_split(self) -> bool:
        """Whether some copy split its last step (reads the device)."""
        return bool(self.copy_split.numpy().any())

    def list_split(self) -> int:
        """Writes ``copy_list`` from ``copy_split``; returns how many copies split (on the CPU, from the host: the
        substeps are then launched over that many copies only), or -1 on CUDA (listed on the device, not read)."""
        m = self.model
        if m.device.is_cpu:
            split = np.flatnonzero(self.copy_split.numpy())
            listed = self.copy_list.numpy()  # the array's memory: a CPU array's numpy view
            listed[: len(split)] = split
            listed[len(split):] = -1
            return len(split)
        self.list_launch(record=False)
        return -1

    def list_launch(self, *, record: bool):
        """The device launch writing ``copy_list`` from ``copy_split`` (one thread; CUDA's listing, which a captured
        graph replays every step)."""
        m = self.model
        return wp.launch(
            impact_kernels.eval_split_list,
            dim=1,
            inputs=[self.copy_split, m.copies],
            outputs=[self.copy_list],
            device=m.device,
            record_cmd=record,
        )


def _listed(launch) -> bool:
    """Whether a recorded launch is one of the substeps' kernels that give their threads the listed copies."""
    kernel = getattr(launch, "kernel", None)
    return kernel is not None and (kernel.key.endswith("_masked") or kernel is impact_kernels.copy_split_copies)


class ListedReplay:
    """The recorded substeps replayed on the CPU over the listed copies only: each launch of a kernel that gives its
    threads the copies of ``copy_list`` runs ``count`` times its threads per copy (its dimension as recorded, over
    every copy, divided by ``copies``); the other launches and host calls as recorded."""

    def __init__(self, launches, copies: int):
        self._replay = Replay(launches)
        self._bounds = [
            (call.bounds, call.bounds.size // copies)
            for x, call in zip(launches, self._replay.calls)
            if _listed(x) and hasattr(call, "bounds")
        ]

    def run(self, count: int) -> None:
        """Replays the launches over the first ``count`` copies of ``copy_list``."""
        for bounds, per_copy in self._bounds:
            bounds.size = bounds.shape[0] = count * per_copy
        self._replay.run()
