"""A world of replicated articulated animats in water: model, states, control and the one physics step.

``World.step(dt)`` runs :class:`warp_animats.physics.PhysicsStep` (forces, then the solver) from ``state`` into
``next_state`` and swaps them; the batched rollouts (:mod:`warp_animats.rollout`) replay the same step's recorded
launches, so a world and an evaluator give the same trajectory bit for bit (``tests/test_physics_step.py``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import mesh as meshlib
from .muscles import DriveArrays, DriveDef, MuscleArrays, MuscleDef, eval_drive_targets, validate_muscles
from .physics import BodyDef, ForceTerm, HingeDef, PhysicsStep, Solver, SolverConfig, build_model, eval_hinge_angles
from .transforms import quat_rotate
from .water import TriangleArrays, Water

__all__ = ["World"]


class World:
    """``copies`` identical animats (bodies and hinges) in one water volume.

    Args:
        bodies: Bodies of one animat (body 0 is the free root).
        hinges: Hinges of one animat.
        water: Water parameters (None: no water, e.g. to test muscles in empty space).
        copies: Number of replicated animats.
        muscles: Muscles of one animat.
        drives: Directly driven hinges of one animat.
        command_count: Commands (network outputs) per animat.
        device: Warp device.
        solver: Time-step options.
        zero_order_hold: Commands and hinge targets hold from the step they are set on until changed, and the step
            after a change kicks across the jump (:class:`warp_animats.physics.Control`): a controller's outputs
            held over its period. Off: each step kicks with the values it finds.

    Attributes:
        model: The articulated model (:class:`warp_animats.physics.Model`).
        physics: The physics step (forces and solver).
        state: The current state; ``next_state`` is the buffer the next step writes.
        control: Hinge targets and commands (:class:`warp_animats.physics.Control`).
        triangles: The surfaces the water acts on.
        muscles: The muscles of every copy (their readings after each force evaluation).
        drives: The directly driven hinges of every copy.
        hinge_q: Hinge angles of the last :meth:`hinge_angles`, float32 [copies * hinges_per_copy], rad.
    """

    def __init__(
        self,
        bodies: list[BodyDef],
        hinges: list[HingeDef],
        *,
        water: Water | None = None,
        copies: int = 1,
        muscles: list[MuscleDef] = (),
        drives: list[DriveDef] = (),
        command_count: int = 0,
        device=None,
        solver: SolverConfig | None = None,
        zero_order_hold: bool = False,
    ):
        self.water = water
        parent = [-1] * len(bodies)
        for h in hinges:
            parent[h.child] = h.parent
        validate_muscles(list(muscles), body_count=len(bodies), parent=parent, command_count=command_count)
        for d in drives:
            if not 0 <= d.hinge < len(hinges) or hinges[d.hinge].drive_ke <= 0.0:
                raise ValueError(f"drive on hinge {d.hinge}: needs an existing hinge with drive_ke > 0")
            if not 0 <= d.command < command_count:
                raise ValueError(f"drive on hinge {d.hinge}: command {d.command} must be in 0..{command_count - 1}")
        self.model = build_model(bodies, hinges, copies=copies, device=device)
        self.device = self.model.device
        surfaces = [meshlib.surface(b.mesh, name=f"body '{b.name}'") for b in bodies]
        self.triangles = TriangleArrays.build(
            surfaces, copies=copies, device=self.device, body_com=self.model.copy_body_com
        )
        self.state = self.model.state()
        self.next_state = self.model.state()
        self.control = self.model.control(command_count, zero_order_hold=zero_order_hold)
        self.hinge_q = wp.zeros(max(self.model.hinge_count, 1), dtype=float, device=self.device)
        self.command_count = command_count
        rest_q = self.state.body_q.numpy()[: len(bodies)].astype(np.float64)
        self.muscles = MuscleArrays.build(
            list(muscles),
            rest_body_q=rest_q,
            copies=copies,
            bodies_per_copy=len(bodies),
            commands_per_copy=command_count,
            device=self.device,
        )
        self.drives = DriveArrays.build(list(drives), self.model, commands_per_copy=command_count, device=self.device)
        self.physics = PhysicsStep(
            self.model,
            Solver(self.model, solver),
            water=water,
            triangles=self.triangles if water is not None else None,
            muscles=self.muscles,
        )
        self._checked_dt = set()

    @property
    def copies(self) -> int:
        """Number of replicated animats."""
        return self.model.copies

    @property
    def force_terms(self) -> list[ForceTerm]:
        """Extra forces of every step (``term(state)`` adds to ``state.body_f``); append to add one."""
        return self.physics.force_terms

    def eval_forces(self, state=None) -> None:
        """Evaluates the forces of a step from ``state`` (default: the current state) into its ``body_f``."""
        self.physics.eval_forces(self.state if state is None else state, self.control)

    def set_commands(self, command) -> None:
        """Sets every copy's commands (array-like [copies, command_count] or a device array) and drive targets."""
        if not isinstance(command, wp.array):
            command = np.asarray(command, dtype=np.float32).reshape(-1)
            self.control.command.assign(command)
        else:
            wp.copy(self.control.command, command)
        eval_drive_targets(self.drives, self.control.command, self.control.hinge_target)

    def check_step(self, dt: float) -> None:
        """Raises ValueError if ``dt`` is too coarse for an explicit hinge torque (checked once per step size)."""
        if dt not in self._checked_dt:
            self.model.check_step(dt)
            self._checked_dt.add(dt)

    def step(self, dt: float) -> None:
        """One physics step of ``dt`` seconds."""
        self.check_step(dt)
        self.physics.step(self.state, self.next_state, self.control, dt)
        self.state, self.next_state = self.next_state, self.state

    def simulate(self, seconds: float, dt: float) -> None:
        """Steps ``round(seconds / dt)`` times."""
        for _ in range(round(seconds / dt)):
            self.step(dt)

    def reset_history(self) -> None:
        """Forgets the twist history of both state buffers (the next step evaluates forces at the state's twist)."""
        self.state.clear_history()
        self.next_state.clear_history()
        self.physics.reset_history()

    def hinge_angles(self) -> np.ndarray:
        """Hinge angles of the current state, shape [copies, hinges_per_copy], rad (a new array: on the CPU
        ``numpy()`` is a view of the buffer the next call overwrites)."""
        eval_hinge_angles(self.model, self.state.body_q, self.hinge_q)
        return self.hinge_q.numpy()[: self.model.hinge_count].reshape(self.copies, -1).copy()

    def com_positions(self) -> np.ndarray:
        """World centre of mass of every body, shape [copies, bodies_per_copy, 3], m."""
        q = self.state.body_q.numpy().reshape(self.copies, self.model.bodies_per_copy, 7)
        com = self.model.copy_body_com
        return q[..., :3] + quat_rotate(q[..., 3:], np.broadcast_to(com, q[..., :3].shape))
