"""What changes during a rollout (:class:`State`) and what the controller sets (:class:`Control`).

A state carries, besides the pose and twist, the twist history that the step's second-order force velocity needs
(``kernels/articulation.py::eval_force_velocity``): the twist the step that made it started from and the twist it
wrote. A twist changed from outside (a reset, a frozen copy) no longer equals ``body_qd_last``, and the next step
then evaluates its forces at the twist as it is. It also carries the hinge multipliers of that step, the direct
solve's first guess (which moves only its iterations' count and rounding). :meth:`State.assign` copies all of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

__all__ = ["Control", "State"]


@dataclass
class State:
    """Pose, twist and accumulated wrench of every body.

    Attributes:
        body_q: Transforms of the body origins, transform [B], world (position m, rotation xyzw).
        body_qd: Twists (angular velocity rad/s, velocity of the centre of mass m/s), spatial_vector [B], world.
        body_f: Wrenches the next step applies (torque about the centre of mass N m, force N), spatial_vector [B],
            world; the forces of a step overwrite it.
        body_qd_prev: The twist the step that made this state started from, spatial_vector [B].
        body_qd_last: The twist that step wrote, spatial_vector [B].
        hinge_multiplier: The multipliers of each hinge's hinge-point and axis rows summed over the step that made
            this state by the direct solve (the first five entries; position level: kg m for the points, kg m^2
            for the axes) and 1 in the sixth where its angle row (an end stop, a servo) was active in that step or
            the solve re-evaluated its Jacobian, else 0, spatial_vector [max(H, 1)]. The next direct solve starts
            from them where no hinge of the copy has a 1 there.
    """

    body_q: wp.array
    body_qd: wp.array
    body_f: wp.array
    body_qd_prev: wp.array
    body_qd_last: wp.array
    hinge_multiplier: wp.array

    def clear_history(self) -> None:
        """Forgets the twist history (the next step evaluates its forces at the state's twist) and the hinge
        multipliers (the next direct solve starts from zero)."""
        self.body_qd_prev.zero_()
        self.body_qd_last.zero_()
        self.hinge_multiplier.zero_()

    def assign(self, other: State) -> None:
        """Copies ``other``'s pose, twist, twist history and hinge multipliers into this state (its arrays keep
        their addresses)."""
        wp.copy(self.body_q, other.body_q)
        wp.copy(self.body_qd, other.body_qd)
        wp.copy(self.body_qd_prev, other.body_qd_prev)
        wp.copy(self.body_qd_last, other.body_qd_last)
        wp.copy(self.hinge_multiplier, other.hinge_multiplier)


@dataclass
class Control:
    """Inputs the controller sets between steps.

    Attributes:
        hinge_target: Target angle of every hinge (set by drives; 0 otherwise), float32 [H], rad.
        command: Commands ``s`` in [0, 1] of every copy (muscle activations, drive targets mapped onto the hinge
            limits), float32 [copies * command_count]; 0.5 relaxes a spring pair.
        command_count: Commands per copy.
        command_prev: With a zero-order hold, the commands the last step kicked with, float32
            [copies * command_count]; NaN: none (held at rest before). None: no hold.
        hinge_target_prev: With a zero-order hold, the hinge targets the last step kicked with, float32 [H], rad;
            NaN: none. None: no hold.

    With a zero-order hold (``command_prev`` set) commands and targets hold from the step they are set on until
    changed. A step's kick spans half a step on each side of its start, so the step after a change kicks with the
    mean of the muscle tensions and drive springs under the old and the new values (the exact impulse of a force
    that jumps at the step's start), with NaN before with half of them; every step then stores what it used. The
    forces it evaluates (``PhysicsStep.eval_forces``) are that kick's. Values set anew at every step as samples
    of a smooth signal are then taken half a step late. Without the hold each step kicks with the values it finds.
    """

    hinge_target: wp.array
    command: wp.array
    command_count: int = 0
    command_prev: wp.array | None = None
    hinge_target_prev: wp.array | None = None

    def hold(self) -> None:
        """Marks the next step as the first from rest (the animat held before it): its muscles and drives kick by
        half. Needs the zero-order hold."""
        if self.command_prev is None:
            raise ValueError("Control.hold needs a zero-order hold (Model.control(..., zero_order_hold=True))")
        self.command_prev.fill_(float("nan"))
        self.hinge_target_prev.fill_(float("nan"))
