"""The time step of the articulated bodies: warp.sim's unconstrained rigid-body step, then every copy's hinges
projected Gauss-Seidel style (XPBD with start-of-step lever arms, ``kernels/articulation.py``) or, with
``SolverConfig(solver="direct")``, solved jointly (``kernels/articulation_direct.py``).

``Solver.step(state_in, state_out, control, dt)`` applies the wrenches in ``state_in.body_f`` and writes
``state_out`` (pose, twist and twist history); it reads ``control.hinge_target`` for servo hinges. One thread owns
one copy, so results do not depend on the order threads run in. Second order where nothing impacts; servo drives
are first order. With added mass (``Model.has_added_mass``) both run as their effective-3x3-mass variants
(``kernels/added_mass.py``, ``articulation.solve_hinges_added_mass``; ``docs/design/added_mass.md``). Given
``Solver.inverse_mass6`` (implicit drag) the direct projection moves each body with that 6x6 inverse mass.
Rationale and measurements: ``docs/design/physics.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import added_mass
from ..kernels import articulation as articulation_kernels
from ..kernels import articulation_direct as direct_kernels
from ..kernels import impacts as impact_kernels
from ..placeholders import placeholder
from ..scene.spec import IMPACT_MODES, JOINT_SOLVERS
from . import backend
from .model import Model
from .state import Control, State

__all__ = ["JOINT_SOLVERS", "Solver", "SolverConfig"]


@dataclass(frozen=True)
class SolverConfig:
    """Options of the time step.

    Attributes:
        iterations: Gauss-Seidel passes over each animat's hinges per step (``solver="gauss_seidel"`` only).
        solver: The hinge projection: ``"gauss_seidel"`` (default) or ``"direct"`` (all hinges of a copy solved
            jointly, ``newton_iterations`` times a step; docs/design/throughput.md, "A direct hinge solve").
        newton_iterations: The most Newton iterations of the direct solve per step (``solver="direct"`` only).
        newton_relinearize_after: Chord iterations (the step's start's Jacobian) after which an unconverged direct
            solve goes on only with Newton iterations (the Jacobian re-evaluated at each iterate), while they shrink
            the residual and no body turns by more than a radian in the step (``solver="direct"`` only;
            docs/design/throughput.md, "0.7.2").
        newton_tolerance: The direct solve stops iterating once every hinge's residual is below this: its
            hinge-point gap relative to ``1 + |P|`` (``P``: the parent's hinge point, m), its axes' misalignment
            (rad) and its angle row's residual relative to ``1 + |theta|`` (rad): float32 rounds them so.
        impacts: How a hard limit's impact is resolved: ``"step"`` (default) at the end of the step it falls in
            (first order); ``"refined"``: a copy's step that brings a hinge onto a hard limit is taken again in
            ``impact_substeps`` substeps (``physics.impacts``: first order in the substep).
        impact_substeps: Substeps of a step split at an impact (``impacts="refined"`` only).
    """

    iterations: int = 4
    solver: str = "gauss_seidel"
    newton_iterations: int = 32
    newton_relinearize_after: int = 8
    newton_tolerance: float = 1e-7
    impacts: str = "step"
    impact_substeps: int = 8

    def __post_init__(self):
        for name in ("iterations", "newton_iterations", "newton_relinearize_after", "impact_substeps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"SolverConfig.{name} must be a positive integer, got {value!r}")
        tol = self.newton_tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol < 0.0:
            raise ValueError(f"SolverConfig.newton_tolerance must be a non-negative finite number, got {tol!r}")
        if self.impacts not in IMPACT_MODES:
            allowed = ", ".join(repr(s) for s in IMPACT_MODES)
            raise ValueError(
                f"SolverConfig.impacts ([simulation] impacts) must be one of {allowed}, got {self.impacts!r}"
            )
        if self.solver not in JOINT_SOLVERS:
            allowed = ", ".join(repr(s) for s in JOINT_SOLVERS)
            raise ValueError(f"SolverConfig.solver (joint_solver) must be one of {allowed}, got {self.solver!r}")


class Solver:
    """Steps a :class:`Model`'s bodies and projects its hinges; holds the projection's scratch arrays.

    Args:
        model: The model.
        config: Time-step options.

    Attributes:
        inverse_mass6: None, or each body's inverse mass with which the direct projection moves it,
            spatial_matrix [B], world frame (rows and columns angular then linear; ``(M - dt J / 2)^-1`` of the
            implicit drag, written every step by ``water.eval_implicit_drag``). Needs ``solver="direct"``.
    """

    def __init__(self, model: Model, config: SolverConfig | None = None):
        self.model = model
        self.config = config or SolverConfig()
        n, d = model.body_count, model.device
        self._lambda = wp.zeros(max(model.hinge_count, 1), dtype=float, device=d)
        self._dx = wp.zeros(n, dtype=wp.vec3, device=d)
        self._dphi = wp.zeros(n, dtype=wp.vec3, device=d)
        self._inv_inertia_w = wp.zeros(n, dtype=wp.mat33, device=d)
        # with added mass: the world-frame 3x3 effective inverse masses of the hinge projection
        self._inv_mass_w = wp.zeros(n, dtype=wp.mat33, device=d) if model.has_added_mass else None
        self.inverse_mass6: wp.array | None = None
        self._no_mass6 = wp.zeros(1, dtype=wp.spatial_matrix, device=d)
        if self.config.solver == "direct":  # the direct solve's per-copy scratch (rows, their Jacobians, a matrix)
            nh = max(model.hinge_count, 1)
            self._limit_lambda = wp.zeros(nh, dtype=float, device=d)
            nhc = model.hinges_per_copy
            parent, child = model.hinge_parent.numpy()[:nhc].tolist(), model.hinge_child.numpy()[:nhc].tolist()
            order = direct_kernels.elimination_order(parent, child) or [0]
            self._hinge_order = wp.array(order, dtype=wp.int32, device=d)
            # each block's envelope start: topology, computed once here rather than every step in the kernel
            first = direct_kernels.envelope_first(parent, child, order) if nhc else [0]
            self._block_first = wp.array(first, dtype=wp.int32, device=d)
            # cos and sin of each limit's half, (lower, upper), clamped to [-pi, pi] (what a hinge angle can be): the
            # solve tells a crossed limit from the half angle's sine and cosine without an atan2
            lo = np.clip(model.hinge_lower.numpy().astype(np.float64), -math.pi, math.pi) / 2.0
            hi = np.clip(model.hinge_upper.numpy().astype(np.float64), -math.pi, math.pi) / 2.0
            half = np.stack([np.cos(lo), np.sin(lo), np.cos(hi), np.sin(hi)], axis=-1).reshape(-1, 4)
            self._limit_half = wp.array(half if len(half) else np.zeros((1, 4)), dtype=wp.vec4, device=d)
            self._hinge_kind = wp.zeros(nh, dtype=wp.int32, device=d)
            self._hinge_factored = wp.zeros(nh, dtype=wp.int32, device=d)
            # per-copy scratch, one slot per copy; on the CPU a launch runs its threads (copies) one after another,
            # so one slot serves them all and stays in cache (docs/design/throughput.md, "0.6.0")
            self._scratch_slots = 1 if wp.get_device(d).is_cpu else model.copies
            blocks = self._scratch_slots * max(nhc, 1)
            self._block_jac = wp.zeros(2 * blocks, dtype=wp.spatial_matrix, device=d)
            self._block_axes = wp.zeros(blocks, dtype=wp.mat33, device=d)  # rows: the axis rows' normals, -axis
            self._block_move = wp.zeros(2 * blocks, dtype=wp.spatial_matrix, device=d)
            self._block_matrix = wp.zeros(blocks * max(nhc, 1), dtype=wp.spatial_matrix, device=d)
            self._block_factor = wp.zeros(blocks * max(nhc, 1), dtype=wp.spatial_matrix, device=d)
            self._block_factor_inv = wp.zeros(blocks, dtype=wp.spatial_matrix, device=d)
            self._block_rhs = wp.zeros(blocks, dtype=wp.spatial_vector, device=d)
            self._block_sol = wp.zeros(blocks, dtype=wp.spatial_vector, device=d)
            # each body's iterate (centre of mass, rotation), by slot
            self._iterate = wp.zeros(self._scratch_slots * model.bodies_per_copy, dtype=wp.transform, device=d)

    def step(self, state_in: State, state_out: State, control: Control, dt: float, *, mask=None) -> None:
        """Advances ``state_in`` by ``dt`` seconds into ``state_out`` with the wrenches in ``state_in.body_f``.

        ``mask``: optional int32 [copies], the copies to step, then -1 (``ImpactSplit.copy_list``): only the listed
        copies are stepped and projected, the others' ``state_out`` left as it was (the substeps of refined
        impacts)."""
        self._launches(state_in, state_out, control, dt, record=False, mask=mask)

    def record_step(self, state_in: State, state_out: State, control: Control, dt: float, *, mask=None) -> list:
        """The launches of :meth:`step`, recorded (``wp.Launch`` objects to replay with ``.launch()``)."""
        return self._launches(state_in, state_out, control, dt, record=True, mask=mask)

    def _launches(self, state_in, state_out, control, dt, *, record, mask=None):
        m = self.model
        if m.has_added_mass:  # effective 3x3 masses (docs/design/added_mass.md); the default path is untouched
            out = [added_mass.integrate_bodies_added_mass(m, state_in, state_out, dt, record=record, mask=mask)]
        else:
            out = [backend.integrate_bodies(m, state_in, state_out, dt, record=record, mask=mask)]
        if m.hinges_per_copy == 0:
            out.append(
                wp.launch(
                    articulation_kernels.store_twist,
                    dim=m.body_count,
                    inputs=[state_in.body_qd, state_out.body_qd],
                    outputs=[state_out.body_qd_prev, state_out.body_qd_last],
                    device=m.device,
                    record_cmd=record,
                )
            )
            return out
        # with added mass: the 3x3 effective inverse masses and (I + D)^-1 (the scalar masses unread); without:
        # the scalar ones (the 3x3 arguments unread, given any mat33 array of the bodies)
        added = m.has_added_mass
        # the model, the control and the step's bodies, read by both projections; then each one's own
        inputs = [
            state_in.body_q,
            state_in.body_qd,
            m.body_com,
            m.body_inv_mass,
            m.body_eff_inv_inertia if added else m.body_inv_inertia,
            m.body_eff_inv_mass if added else m.body_inv_inertia,
            m.hinge_parent,
            m.hinge_child,
            m.hinge_X_p,
            m.hinge_X_c,
            m.hinge_axis,
            m.hinge_lower,
            m.hinge_upper,
            m.hinge_limit_ke,
            m.hinge_servo_ke,
            control.hinge_target,
        ]
        outputs = [
            self._dx,
            self._dphi,
            self._inv_inertia_w,
            self._inv_mass_w if added else self._inv_inertia_w,
            state_out.body_q,
            state_out.body_qd,
            state_out.body_qd_prev,
            state_out.body_qd_last,
        ]
        sizes = [m.hinges_per_copy, m.bodies_per_copy]
        if self.inverse_mass6 is not None and self.config.solver != "direct":
            raise ValueError(
                "Solver.inverse_mass6 (implicit drag) needs SolverConfig.solver = 'direct' ([simulation] joint_solver)"
            )
        if self.config.solver == "direct":  # kernels/articulation_direct.py, with its scratch arrays
            kernel = direct_kernels.solve_hinges_direct_added_mass if added else direct_kernels.solve_hinges_direct
            if mask is not None:
                kernel = (impact_kernels.solve_hinges_direct_added_mass_masked if added
                          else impact_kernels.solve_hinges_direct_masked)
            mass6 = self._no_mass6
            if self.inverse_mass6 is not None:
                kernel, mass6 = direct_kernels.solve_hinges_direct_mass6, self.inverse_mass6
                if mask is not None:
                    kernel = impact_kernels.solve_hinges_direct_mass6_masked
            inputs.insert(6, mass6)
            c = self.config
            inputs += [self._hinge_order, self._block_first, state_in.hinge_multiplier, self._limit_half, *sizes,
                       c.newton_iterations, float(c.newton_tolerance), c.newton_relinearize_after, self._scratch_slots,
                       placeholder(wp.int32, m.device) if mask is None else mask]
            scratch = [self._hinge_kind, self._hinge_factored, self._block_jac, self._block_axes, self._block_move,
                       self._block_matrix, self._block_factor, self._block_factor_inv, self._block_rhs, self._block_sol]
            outputs = [self._lambda, self._limit_lambda, *scratch, *outputs, self._iterate, state_out.hinge_multiplier]
        else:
            kernel = articulation_kernels.solve_hinges_added_mass if added else articulation_kernels.solve_hinges
            if mask is not None:
                kernel = impact_kernels.solve_hinges_added_mass_masked if added else impact_kernels.solve_hinges_masked
            inputs += [*sizes, self.config.iterations, placeholder(wp.int32, m.device) if mask is None else mask]
            outputs = [self._lambda, *outputs]
        out.append(
            wp.launch(
                kernel,
                dim=m.copies,
                inputs=[*inputs, float(dt)],
                outputs=outputs,
                device=m.device,
                record_cmd=record,
            )
        )
        return out
