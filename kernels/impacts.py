"""Hard-limit impacts in refined steps (``[simulation] impacts = "refined"``): the kernels around the substeps.

A copy whose step brought a hinge onto a hard limit from inside (:func:`eval_new_impacts`) takes that step again
from its start in ``K`` substeps (``physics.impacts``); :func:`copy_split_copies` writes their end state over the
step's. The kicks stay those of a variable-step Verlet (the kick at a step's start spans half the step before and
half the step after): :func:`scale_kick` scales a copy's forces, gravity included, by ``(h_before + h) / (2 h)``,
``h_before`` the step that wrote its state (``dt / K`` after a split, else ``dt``), so a step of the same length as
the one before is untouched; with implicit drag :func:`eval_kick_lengths` gives the kick's length to its velocity
change instead. One thread per copy or body; no atomics.
"""

import warp as wp

from . import added_mass, articulation, articulation_direct, joints, muscles, water, water_implicit
from .articulation import written_by_last_step
from .joints import hinge_angle
from .listed import listed_body

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})

_MODULE = wp.get_module(__name__)

#: A hinge this close to a hard limit (rad) is on it: the projection leaves it there to float32 rounding of the angle
#: (~1e-6 rad); a step's motion near a limit is 1e-3 to 1e-1 rad.
CONTACT_TOLERANCE = wp.constant(1.0e-4)


@wp.func
def on_limit(theta: float, lower: float, upper: float):
    """-1 on (or past) the lower limit, +1 on the upper, else 0."""
    side = int(0)
    if theta <= lower + CONTACT_TOLERANCE:
        side = -1
    elif theta >= upper - CONTACT_TOLERANCE:
        side = 1
    return side


@wp.kernel
def eval_new_impacts(
    body_q_start: wp.array(dtype=wp.transform),
    body_q: wp.array(dtype=wp.transform),
    hinge_parent: wp.array(dtype=wp.int32),
    hinge_child: wp.array(dtype=wp.int32),
    hinge_X_p: wp.array(dtype=wp.transform),
    hinge_X_c: wp.array(dtype=wp.transform),
    hinge_axis: wp.array(dtype=wp.vec3),
    hinge_lower: wp.array(dtype=float),
    hinge_upper: wp.array(dtype=float),
    hinge_limit_ke: wp.array(dtype=float),
    hinges_per_copy: int,
    # outputs
    copy_split: wp.array(dtype=wp.int32),
):
    """``copy_split[n]`` 1 where a hard limit of copy ``n`` holds a hinge at the step's end (``body_q``) that was not
    on that limit at its start (``body_q_start``), else 0."""
    n = wp.tid()
    split = int(0)
    for h in range(hinges_per_copy):
        j = n * hinges_per_copy + h
        if hinge_limit_ke[j] == 0.0:
            bp = hinge_parent[j]
            bc = hinge_child[j]
            lower = hinge_lower[j]
            upper = hinge_upper[j]
            end = on_limit(hinge_angle(body_q[bp], body_q[bc], hinge_X_p[j], hinge_X_c[j], hinge_axis[j]), lower, upper)
            if end != 0:
                start = hinge_angle(body_q_start[bp], body_q_start[bc], hinge_X_p[j], hinge_X_c[j], hinge_axis[j])
                if on_limit(start, lower, upper) != end:
                    split = 1
    copy_split[n] = split


@wp.func
def step_before(copy_split_before: wp.array(dtype=wp.int32), b: int, bodies_per_copy: int, substeps: int, dt: float):
    """The length of the step that wrote body ``b``'s state: ``dt / substeps`` where its copy's last step was split,
    else ``dt``."""
    before = dt
    if copy_split_before[b // bodies_per_copy] != 0:
        before = dt / float(substeps)
    return before


def _scale_kick_kernel(masked: bool = False):
    """``scale_kick``; with ``masked`` thread ``b`` for body ``b % per-copy`` of copy ``copy_list[b // per-copy]``
    (-1: none; the first substep of a split step)."""

    def scale_kick(
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
        copy_split_before: wp.array(dtype=wp.int32),
        body_mass: wp.array(dtype=float),
        gravity: wp.vec3,
        bodies_per_copy: int,
        substeps: int,
        dt: float,
        step: float,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_f: wp.array(dtype=wp.spatial_vector),
    ):
        """The wrench of a step of length ``step`` whose state a step of ``dt / substeps`` (``copy_split_before``) or
        ``dt`` wrote, scaled by ``(h_before + step) / (2 step)`` with the gravity it adds; unchanged where the lengths
        are equal or the state is not the one a step wrote (``body_qd`` differs from ``body_qd_last``: a reset)."""
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        before = step_before(copy_split_before, b, bodies_per_copy, substeps, dt)
        if before != step and written_by_last_step(body_qd[b], body_qd_last[b]):
            c = (before + step) / (2.0 * step)
            f = body_f[b]
            body_f[b] = wp.spatial_vector(
                c * wp.spatial_top(f), c * wp.spatial_bottom(f) + ((c - 1.0) * body_mass[b]) * gravity
            )

    return wp.Kernel(scale_kick, key="scale_kick" + ("_masked" if masked else ""), module=_MODULE)


scale_kick = _scale_kick_kernel()


def _kick_lengths_kernel(masked: bool = False):
    """``eval_kick_lengths``; with ``masked`` thread ``b`` for body ``b % per-copy`` of copy
    ``copy_list[b // per-copy]`` (-1: none; the first substep of a split step)."""

    def eval_kick_lengths(
        body_qd: wp.array(dtype=wp.spatial_vector),
        body_qd_last: wp.array(dtype=wp.spatial_vector),
        copy_split_before: wp.array(dtype=wp.int32),
        bodies_per_copy: int,
        substeps: int,
        dt: float,
        step: float,
        copy_list: wp.array(dtype=wp.int32),
        mask_bodies_per_copy: int,
        # outputs
        body_kick: wp.array(dtype=float),
    ):
        """Each body's kick length for a step of length ``step``, ``(h_before + step) / 2`` (implicit drag: the velocity
        change it integrates; :func:`scale_kick` for explicit forces), ``step`` where the state is not a step's."""
        b = wp.tid()
        if wp.static(masked):  # thread b: a body of a listed copy
            b = listed_body(copy_list, b, mask_bodies_per_copy)
            if b < 0:
                return
        before = step_before(copy_split_before, b, bodies_per_copy, substeps, dt)
        kick = step
        if before != step and written_by_last_step(body_qd[b], body_qd_last[b]):
            kick = 0.5 * (before + step)
        body_kick[b] = kick

    return wp.Kernel(eval_kick_lengths, key="eval_kick_lengths" + ("_masked" if masked else ""), module=_MODULE)


eval_kick_lengths = _kick_lengths_kernel()


@wp.kernel
def copy_split_copies(
    copy_list: wp.array(dtype=wp.int32),
    src_q: wp.array(dtype=wp.transform),
    src_qd: wp.array(dtype=wp.spatial_vector),
    src_qd_prev: wp.array(dtype=wp.spatial_vector),
    src_qd_last: wp.array(dtype=wp.spatial_vector),
    src_multiplier: wp.array(dtype=wp.spatial_vector),
    bodies_per_copy: int,
    hinges_per_copy: int,
    # outputs
    dst_q: wp.array(dtype=wp.transform),
    dst_qd: wp.array(dtype=wp.spatial_vector),
    dst_qd_prev: wp.array(dtype=wp.spatial_vector),
    dst_qd_last: wp.array(dtype=wp.spatial_vector),
    dst_multiplier: wp.array(dtype=wp.spatial_vector),
):
    """Copies the pose, twist, twist history and hinge multipliers of the listed copies: thread ``n`` those of copy
    ``copy_list[n]`` (-1: none)."""
    n = copy_list[wp.tid()]
    if n < 0:
        return
    for k in range(bodies_per_copy):
        b = n * bodies_per_copy + k
        dst_q[b] = src_q[b]
        dst_qd[b] = src_qd[b]
        dst_qd_prev[b] = src_qd_prev[b]
        dst_qd_last[b] = src_qd_last[b]
    for h in range(hinges_per_copy):
        j = n * hinges_per_copy + h
        dst_multiplier[j] = src_multiplier[j]


@wp.kernel
def eval_split_list(
    copy_split: wp.array(dtype=wp.int32),
    copies: int,
    # outputs
    copy_list: wp.array(dtype=wp.int32),
):
    """One thread: ``copy_list`` the copies with ``copy_split`` set, in increasing order, then -1 (on the device; the
    CPU writes the same list from the host)."""
    k = int(0)
    for n in range(copies):
        if copy_split[n] != 0:
            copy_list[k] = n
            k += 1
    for n in range(k, copies):
        copy_list[n] = -1


@wp.kernel
def store_split(
    copy_split: wp.array(dtype=wp.int32),
    # outputs
    copy_split_before: wp.array(dtype=wp.int32),
):
    """Keeps which copies' last step was split (the next step's :func:`scale_kick` reads it)."""
    n = wp.tid()
    copy_split_before[n] = copy_split[n]


#: The substeps' kernels: the step's own with each thread given a copy of ``copy_list`` (the copies that split, then
#: -1; on the CPU launched over the listed copies only), compiled in this module so that the step's own do not grow.
eval_water_centroid_masked = water._water_kernel(False, False, masked=True, module=_MODULE)
eval_water_exact_masked = water._water_kernel(True, False, masked=True, module=_MODULE)
eval_water_centroid_implicit_masked = water._water_kernel(False, True, masked=True, module=_MODULE)
eval_water_exact_implicit_masked = water._water_kernel(True, True, masked=True, module=_MODULE)
eval_water_exact_implicit_planar_masked = water._water_kernel(True, True, planar_only=True, masked=True, module=_MODULE)
solve_hinges_masked = articulation._hinge_solver(False, masked=True, module=_MODULE)
solve_hinges_added_mass_masked = articulation._hinge_solver(True, masked=True, module=_MODULE)
solve_hinges_direct_masked = articulation_direct._direct_solver(False, masked=True, module=_MODULE)
solve_hinges_direct_added_mass_masked = articulation_direct._direct_solver(True, masked=True, module=_MODULE)
solve_hinges_direct_mass6_masked = articulation_direct._direct_solver(False, True, masked=True, module=_MODULE)
eval_implicit_drag_masked = water_implicit._implicit_drag_kernel(masked=True, module=_MODULE)
eval_muscles_masked = muscles._muscles_kernel(masked=True, module=_MODULE)
integrate_bodies_added_mass_masked = added_mass._integrate_added_mass_kernel(masked=True, module=_MODULE)
eval_force_velocity_masked = articulation._force_velocity_kernel(masked=True, module=_MODULE)
eval_hinge_torques_masked = joints._hinge_torques_kernel(masked=True, module=_MODULE)
eval_added_mass_forces_masked = added_mass._added_mass_forces_kernel(masked=True, module=_MODULE)
scale_kick_masked = _scale_kick_kernel(masked=True)
eval_kick_lengths_masked = _kick_lengths_kernel(masked=True)
