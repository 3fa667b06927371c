"""One physics step, the only one: forces (water, muscles, hinge springs and end stops, extra force terms) on a
state, then the solver. ``World``, ``Evaluator`` and the benchmarks all run it, directly or recorded and replayed.

Velocity-dependent forces are evaluated at the step's twist extrapolated to its start (``body_qd_force``), which
makes the step second order in them. The first force stores into ``body_f`` (no clearing launch) and the others add
to it, so the forces of a step never depend on what an earlier step left there. With added mass, the water's part
ends with its Kirchhoff and Munk terms (``added_mass.eval_added_mass_forces``, docs/design/added_mass.md). With
implicit drag (``Water.drag_integration``) the water reads the step's start twist and the step's wrenches are then
rewritten (``water.eval_implicit_drag``) so that the solver's velocity step is linearly implicit in the drag.
With a zero-order hold (``Control.command_prev``) muscles and drive springs kick across a change of their values
since the last step, and the step then stores the values it used. With refined impacts (``SolverConfig.impacts``) a
copy's step that brought a hinge onto a hard limit is then taken again in substeps (``physics.impacts``).
"""

from __future__ import annotations

from collections.abc import Callable

import warp as wp

from .. import added_mass
from ..kernels import articulation as articulation_kernels
from ..kernels import impacts as impact_kernels
from ..kernels import joints as joint_kernels
from ..kernels import muscles as muscle_kernels
from ..muscles import MuscleArrays, eval_muscles
from ..placeholders import placeholder
from ..water import TriangleArrays, Water, eval_implicit_drag, eval_water
from .backend import HostCall
from .impacts import ImpactSplit, ListedReplay
from .model import Model
from .solver import Solver
from .state import Control, State

__all__ = ["ForceTerm", "PhysicsStep", "eval_hinge_angles"]

#: An extra force: ``term(state)`` adds its wrenches to ``state.body_f`` (with Warp launches, so it replays and
#: captures like the built-in forces).
ForceTerm = Callable[[State], None]


def eval_hinge_angles(model: Model, body_q: wp.array, hinge_q: wp.array, *, record: bool = False):
    """Writes every hinge angle of ``body_q`` (rad, float32 [H]) into ``hinge_q``; with ``record`` returns the
    launch (or None without hinges)."""
    if model.hinge_count == 0:
        return None
    return wp.launch(
        joint_kernels.eval_hinge_angles,
        dim=model.hinge_count,
        inputs=[body_q, model.hinge_parent, model.hinge_child, model.hinge_X_p, model.hinge_X_c, model.hinge_axis],
        outputs=[hinge_q],
        device=model.device,
        record_cmd=record,
    )


class PhysicsStep:
    """Forces and solver of one physics step of a :class:`Model`.

    Args:
        model: The articulated model.
        solver: Its solver.
        water: Water parameters (None: no water).
        triangles: The bodies' surfaces the water acts on (needed with ``water``).
        muscles: The muscles of every copy (None: none).

    Attributes:
        force_terms: Extra forces, applied after the built-in ones in every step and every recording made after
            they were added.
        body_qd_force: The twist at which the last evaluated forces read velocities, spatial_vector [B], world
            (after a step that refined impacts split: its last substep's, for every copy).
        added_mass_terms: Whether a model with added mass gets its Kirchhoff and Munk terms (default True; False
            only to measure their effect), read by every later step and recording.
        implicit_drag: Whether the water's drag is integrated linearly implicitly (``Water.drag_integration``).
        drag_jac: The drag Jacobians of the last evaluated forces, spatial_matrix [B], body frame (None unless
            ``implicit_drag``).
    """

    def __init__(
        self,
        model: Model,
        solver: Solver,
        *,
        water: Water | None = None,
        triangles: TriangleArrays | None = None,
        muscles: MuscleArrays | None = None,
    ):
        if water is not None and triangles is None:
            raise ValueError("PhysicsStep: water needs the bodies' triangles (triangles=...)")
        self.model, self.solver = model, solver
        self.water, self.triangles, self.muscles = water, triangles, muscles
        self.force_terms: list[ForceTerm] = []
        self.body_qd_force = wp.zeros(model.body_count, dtype=wp.spatial_vector, device=model.device)
        self.added_mass_terms = True
        self.implicit_drag = water is not None and water.drag_integration == "implicit"
        self.drag_jac = None
        if self.implicit_drag:  # the projection then moves each body with its drag-augmented 6x6 inverse mass
            if solver.config.solver != "direct" and model.hinges_per_copy > 0:
                raise ValueError(
                    "drag_integration = 'implicit' ([water]) needs joint_solver = 'direct' ([simulation]): the hinge "
                    "projection must move the bodies with the drag's implicit mass"
                )
            self.drag_jac = wp.zeros(model.body_count, dtype=wp.spatial_matrix, device=model.device)
            solver.inverse_mass6 = wp.zeros(model.body_count, dtype=wp.spatial_matrix, device=model.device)
        self.refine_impacts = solver.config.impacts == "refined"
        self._impacts: ImpactSplit | None = None

    def parts(self, state_in: State, state_out: State, control: Control, dt: float) -> dict[str, list]:
        """The recorded launches of one step by part, in the order a step runs them: ``impact_hold`` (with refined
        impacts), ``force_velocity``, ``water``, ``muscles``, ``hinge_torques``, ``force_terms``, ``implicit_drag``
        (with implicit drag), ``solver``, ``hold`` (with a zero-order hold), ``impacts`` (with refined impacts: the
        detection, the substeps where a copy impacted, the store; for profiling; :meth:`record` runs them all)."""
        return self._parts(state_in, state_out, control, dt, record=True)

    def record(self, state_in: State, state_out: State, control: Control, dt: float) -> list:
        """One step from ``state_in`` to ``state_out`` as launches to replay with ``.launch()`` (the arrays are
        bound: replaying reads and writes the same states)."""
        return [x for part in self.parts(state_in, state_out, control, dt).values() for x in part]

    def step(self, state_in: State, state_out: State, control: Control, dt: float) -> None:
        """Evaluates the forces on ``state_in`` and steps it by ``dt`` seconds into ``state_out``."""
        self._parts(state_in, state_out, control, dt, record=False)

    def eval_forces(self, state: State, control: Control) -> None:
        """Evaluates the forces of a step from ``state`` into ``state.body_f`` (and the muscles' readings)."""
        self._forces(state, control, record=False)

    def _forces(self, state, control, *, record, mask=None, muscles=None) -> dict[str, list]:
        muscles = self.muscles if muscles is None else muscles
        m = self.model
        listed = placeholder(wp.int32, m.device) if mask is None else mask
        twist = articulation_kernels.eval_force_velocity if mask is None else impact_kernels.eval_force_velocity_masked
        parts = {
            "force_velocity": [
                wp.launch(
                    twist,
                    dim=m.body_count,
                    inputs=[state.body_qd, state.body_qd_last, state.body_qd_prev, listed, m.bodies_per_copy],
                    outputs=[self.body_qd_force],
                    device=m.device,
                    record_cmd=record,
                )
            ]
        }
        if self.water is not None:
            # implicit drag: at the step's start twist (the implicit step then takes it to the positions' time)
            qd = state.body_qd if self.implicit_drag else self.body_qd_force
            parts["water"] = eval_water(
                self.water, self.triangles, state.body_q, qd, m.body_com, state.body_f,
                overwrite=True, drag_jac=self.drag_jac, record=record,
                mask=None if mask is None else (mask, m.bodies_per_copy),
            )
        else:
            parts["water"] = [HostCall(state.body_f.zero_)]
            if not record:
                state.body_f.zero_()
        if m.has_added_mass and self.added_mass_terms:
            current = self.water.current if self.water is not None else (0.0, 0.0, 0.0)
            kirchhoff = added_mass.eval_added_mass_forces(
                m, state.body_q, self.body_qd_force, state.body_f, current=current, mask=mask, record=record
            )
            parts["water"] = [*(parts["water"] or []), kirchhoff]
        parts["muscles"] = (
            eval_muscles(muscles, state.body_q, self.body_qd_force, m.body_com, control.command, state.body_f,
                         command_prev=control.command_prev, mask=mask,
                         record=record)
            if muscles is not None
            else []
        )
        parts["hinge_torques"] = [self._hinge_torques(state, control, record, mask)] if m.hinge_count else []
        parts["force_terms"] = [HostCall(term, state) for term in self.force_terms]
        if not record:
            for term in self.force_terms:
                term(state)
        return {k: (v or []) if record else [] for k, v in parts.items()}

    def reset_history(self) -> None:
        """Forgets what the last steps left for the next (with refined impacts: which copies split)."""
        if self._impacts is not None:
            self._impacts.reset()

    def _parts(self, state_in, state_out, control, dt, *, record) -> dict[str, list]:
        if self.refine_impacts and self.model.hinge_count:
            return self._parts_refined(state_in, state_out, control, dt, record=record)
        return self._parts_once(state_in, state_out, control, dt, record=record)

    def _parts_refined(self, state_in, state_out, control, dt, *, record) -> dict[str, list]:
        """The step, then for the copies whose step brought a hinge onto a hard limit the same step again in
        substeps (``physics.impacts``)."""
        imp = self._impacts
        if imp is None or imp.control.command is not control.command:
            imp = self._impacts = ImpactSplit(
                self.model, control, substeps=self.solver.config.impact_substeps, muscles=self.muscles
            )
        k, h = imp.substeps, dt / imp.substeps
        hold = HostCall(imp.save_controls, control)
        if not record:
            hold.launch()
        parts = {"impact_hold": [hold]}
        parts.update(self._parts_once(state_in, state_out, control, dt, record=record, kick=(imp, dt, dt)))
        detect = imp.detect(state_in, state_out, record=record)

        def substeps(record_sub):
            sub = [HostCall(imp.work[0].assign, state_in)]
            if not record_sub:
                imp.work[0].assign(state_in)
            for i in range(k):
                src, dst = imp.work[i % 2], imp.work[(i + 1) % 2]
                kick = (imp, dt, h) if i == 0 else None
                # the hold's store after the first substep only: the commands do not change within the step
                once = self._parts_once(src, dst, imp.control, h, record=record_sub, kick=kick, mask=imp.copy_list,
                                        hold=i == 0)
                sub += [x for v in once.values() for x in v]
            sub.append(imp.copy_back(imp.work[k % 2], state_out, record=record_sub))
            return sub

        if not record:  # eager: the substeps only where a copy split
            if imp.any_split():
                imp.list_split()
                substeps(False)
            imp.store(record=False)  # after the substeps: they read the step before's
            return parts
        sub = substeps(True)
        if self.model.device.is_cpu:  # only where a copy split, over those copies: a host check
            replay = ListedReplay(sub, self.model.copies)

            def split():
                count = imp.list_split()
                if count:
                    replay.run(count)

            split = HostCall(split)
        else:  # a captured graph cannot branch on the device's values: every step, kept where a copy split
            listing = imp.list_launch(record=True)
            split = HostCall(lambda: [x.launch() for x in (listing, *sub)])
        parts["impacts"] = [detect, split, imp.store(record=True)]
        return parts

    def _parts_once(
        self, state_in, state_out, control, dt, *, record, kick=None, mask=None, hold=True
    ) -> dict[str, list]:
        # the substeps' muscles read into their own arrays: the readings stay the step's
        muscles = None if mask is None or self.muscles is None else self._impacts.muscles
        parts = self._forces(state_in, control, record=record, mask=mask, muscles=muscles)
        kick_length = None
        if kick is not None:  # refined impacts (split, dt, step): the kick after a step of another length
            listed = mask is not None
            if self.implicit_drag:  # its length, for the implicit velocity change
                lengths = kick[0].kick_lengths(state_in, kick[1], kick[2], record=record, listed=listed)
                kick_length = kick[0].body_kick
            else:  # the explicit forces scaled to it
                lengths = kick[0].scale(state_in, kick[1], kick[2], record=record, listed=listed)
            parts["force_terms"] = [*parts["force_terms"], lengths] if record else []
        if self.implicit_drag:  # every force is in: the step's velocity change made linearly implicit in the drag
            launches = eval_implicit_drag(
                self.model, state_in.body_q, state_in.body_qd, self.drag_jac, state_in.body_f, dt,
                inverse_mass6=self.solver.inverse_mass6, kick=kick_length, mask=mask, record=record,
            )
            parts["implicit_drag"] = launches or []
        if record:
            parts["solver"] = self.solver.record_step(state_in, state_out, control, dt, mask=mask)
        else:
            self.solver.step(state_in, state_out, control, dt, mask=mask)
        if control.command_prev is not None and hold:  # the zero-order hold: what this step kicked with
            store = wp.launch(
                muscle_kernels.store_controls,
                dim=max(control.command.shape[0], control.hinge_target.shape[0]),
                inputs=[control.command, control.hinge_target],
                outputs=[control.command_prev, control.hinge_target_prev],
                device=self.model.device,
                record_cmd=record,
            )
            if record:
                parts["hold"] = [store]
        return parts

    def _hinge_torques(self, state, control, record, mask=None):
        m = self.model
        return wp.launch(
            joint_kernels.eval_hinge_torques if mask is None else impact_kernels.eval_hinge_torques_masked,
            dim=m.copies,
            inputs=[
                state.body_q,
                self.body_qd_force,
                m.hinge_parent,
                m.hinge_child,
                m.hinge_X_p,
                m.hinge_X_c,
                m.hinge_axis,
                m.hinge_stiffness,
                control.hinge_target,
                control.hinge_target if control.hinge_target_prev is None else control.hinge_target_prev,
                m.hinge_damping,
                m.hinge_lower,
                m.hinge_upper,
                m.hinge_limit_ke,
                m.hinge_limit_kd,
                m.hinges_per_copy,
                placeholder(wp.int32, m.device) if mask is None else mask,
            ],
            outputs=[state.body_f],
            device=m.device,
            record_cmd=record,
        )
