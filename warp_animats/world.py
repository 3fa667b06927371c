"""A world of replicated articulated animats in water: the per-step pipeline outside the integrator.

Each physics step: clear ``body_f``, add water forces, muscle forces, hinge torques (and the force terms given),
integrate, swap states. Custom forces stay outside the integrator, as in Newton's examples. Velocity-dependent
forces are evaluated at ``physics.body_qd_force``, the step's twist extrapolated to its start (see
``warp_animats.sim.PhysicsModel.record_force_velocity``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import warp as wp

from . import mesh as meshlib
from . import sim
from .kernels import joints as joint_kernels
from .muscles import (
    DriveArrays,
    DriveDef,
    MuscleArrays,
    MuscleDef,
    eval_drive_targets,
    eval_muscles,
    validate_muscles,
)
from .transforms import quat_rotate
from .water import TriangleArrays, Water, eval_water

#: A force term: ``term(state)`` adds its wrenches to ``state.body_f``.
ForceTerm = Callable[[object], None]


def eval_hinge_angles(physics: sim.PhysicsModel, body_q: wp.array, hinge_q: wp.array) -> None:
    """Writes every hinge angle (rad, [copies * hinges_per_copy]) of ``body_q`` into ``hinge_q``."""
    n = physics.copies * physics.hinges_per_copy
    if n == 0:
        return
    wp.launch(
        joint_kernels.eval_hinge_angles,
        dim=n,
        inputs=[
            body_q,
            physics.hinge_parent,
            physics.hinge_child,
            physics.hinge_X_p,
            physics.hinge_X_c,
            physics.hinge_axis,
        ],
        outputs=[hinge_q],
        device=hinge_q.device,
    )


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
        integrator: Time-step options.
    """

    def __init__(
        self,
        bodies: list[sim.BodyDef],
        hinges: list[sim.HingeDef],
        *,
        water: Water | None = None,
        copies: int = 1,
        muscles: list[MuscleDef] = (),
        drives: list[DriveDef] = (),
        command_count: int = 0,
        device=None,
        integrator: sim.IntegratorConfig | None = None,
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
        self.physics = sim.build(bodies, hinges, copies=copies, device=device, integrator=integrator)
        self.device = self.physics.device
        surfaces = [meshlib.surface(b.mesh, name=f"body '{b.name}'") for b in bodies]
        self.tris = TriangleArrays.build(surfaces, copies=copies, device=self.device, body_com=self.physics.body_com)
        self.state = self.physics.state()
        self._next = self.physics.state()
        self.force_terms: list[ForceTerm] = []
        self.hinge_q = wp.zeros(copies * len(hinges), dtype=float, device=self.device)
        self.command_count = command_count
        #: Commands ``s`` in [0, 1] of every copy, float32 [copies * command_count]; 0.5 relaxes spring pairs.
        self.command = wp.full(max(copies * command_count, 1), 0.5, dtype=float, device=self.device)
        rest_q = self.state.body_q.numpy()[: len(bodies)].astype(np.float64)
        self.muscles = MuscleArrays.build(
            list(muscles),
            rest_body_q=rest_q,
            copies=copies,
            bodies_per_copy=len(bodies),
            commands_per_copy=command_count,
            device=self.device,
        )
        self.drives = DriveArrays.build(list(drives), self.physics, commands_per_copy=command_count, device=self.device)
        self._checked_dt = set()

    @property
    def copies(self) -> int:
        """Number of replicated animats."""
        return self.physics.copies

    def eval_forces(self, state) -> None:
        """Clears ``state.body_f`` and adds water forces, muscle forces, hinge torques and every force term."""
        state.body_f.zero_()
        phys = self.physics
        com = phys.model.body_com
        for launch in phys.record_force_velocity(state):
            launch.launch()
        if self.water is not None:
            eval_water(self.water, self.tris, state.body_q, phys.body_qd_force, com, state.body_f)
        eval_muscles(self.muscles, state.body_q, phys.body_qd_force, com, self.command, state.body_f)
        for launch in phys.record_hinge_torques(state, state.body_f):
            launch.launch()
        for term in self.force_terms:
            term(state)

    def set_commands(self, command) -> None:
        """Sets every copy's commands (array-like [copies, command_count] or a device array) and drive targets."""
        if not isinstance(command, wp.array):
            command = np.asarray(command, dtype=np.float32).reshape(-1)
            self.command.assign(command)
        else:
            wp.copy(self.command, command)
        eval_drive_targets(self.drives, self.command, self.physics.hinge_target)

    def step(self, dt: float) -> None:
        """One physics step of ``dt`` seconds."""
        if dt not in self._checked_dt:
            self.physics.check_step(dt)
            self._checked_dt.add(dt)
        self.eval_forces(self.state)
        self.physics.step(self.state, self._next, dt)
        self.state, self._next = self._next, self.state

    def simulate(self, seconds: float, dt: float) -> None:
        """Steps ``round(seconds / dt)`` times."""
        for _ in range(round(seconds / dt)):
            self.step(dt)

    def hinge_angles(self) -> np.ndarray:
        """Hinge angles of the current state, shape [copies, hinges_per_copy], rad."""
        eval_hinge_angles(self.physics, self.state.body_q, self.hinge_q)
        return self.hinge_q.numpy().reshape(self.copies, -1)

    def com_positions(self) -> np.ndarray:
        """World centre of mass of every body, shape [copies, bodies_per_copy, 3], m."""
        q = self.state.body_q.numpy().reshape(self.copies, self.physics.bodies_per_copy, 7)
        com = self.physics.body_com
        return q[..., :3] + quat_rotate(q[..., 3:], np.broadcast_to(com, q[..., :3].shape))
