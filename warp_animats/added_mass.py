"""Added-mass tensors of the bodies' shapes (ideal fluid at rest, body frame, about the centre) and the launchers
of ``kernels/added_mass.py``.

Ellipsoids: Lamb's closed forms with the coefficients ``alpha0, beta0, gamma0`` integrated numerically
(``scipy.integrate.quad``). Boxes: the equivalent ellipsoid whose semi-axes are the box's sides over ``sqrt(pi)``
(each principal section of the box's area): +5 % on a thin square plate, -4 % on a long strip. Both shapes have
three planes of symmetry, so the 6x6 tensor is two diagonal 3x3 blocks (translation, rotation) with no coupling.
Formulas, errors, the implicit treatment: ``docs/design/added_mass.md``.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .kernels import added_mass as kernels
from .placeholders import placeholder

__all__ = [
    "BOX_SCALE",
    "body_added_mass",
    "box_added_mass",
    "ellipsoid_added_mass",
    "eval_added_mass_forces",
    "explicit_added_mass_term",
    "integrate_bodies_added_mass",
    "lamb_coefficients",
]

#: Semi-axes of a box's equivalent ellipsoid per full side: ``1 / sqrt(pi)`` (an ellipse of semi-axes
#: ``s_j / sqrt(pi)``, ``s_k / sqrt(pi)`` has the area ``s_j s_k`` of the box's face).
BOX_SCALE = 1.0 / math.sqrt(math.pi)


def lamb_coefficients(semi_axes) -> np.ndarray:
    """Lamb's ``(alpha0, beta0, gamma0)`` of an ellipsoid of semi-axes ``(a, b, c)`` (m, > 0), float64 [3]:
    ``alpha0 = a b c int_0^inf du / ((a^2 + u) Delta(u))``, ``Delta = sqrt((a^2 + u)(b^2 + u)(c^2 + u))``, and
    cyclically; they sum to 2 (a sphere: 2/3 each)."""
    from scipy import integrate  # here, not at import: the physics imports this module on every path

    s = np.asarray(semi_axes, dtype=np.float64)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ValueError(f"semi-axes must be three positive lengths, got {semi_axes!r}")
    scale = float(s.max())
    a2 = (s / scale) ** 2  # dimensionless: the coefficients depend on the shape only
    out = np.empty(3)
    for i in range(3):
        # u = t^2 / (1 - t)^2 maps [0, inf) onto [0, 1): the integrand is smooth there, even for a thin axis
        def f(t, i=i):
            u = (t / (1.0 - t)) ** 2
            du = 2.0 * t / (1.0 - t) ** 3
            return du / ((a2[i] + u) * math.sqrt((a2[0] + u) * (a2[1] + u) * (a2[2] + u)))

        # break points where u passes each squared semi-axis (the integrand's scales: far apart for a thin plate)
        points = sorted({float(x / (1.0 + x)) for x in np.sqrt(a2) if x < 1.0})
        val, _ = integrate.quad(f, 0.0, 1.0, points=points or None, limit=400, epsabs=0.0, epsrel=1e-12)
        out[i] = float(np.prod(np.sqrt(a2))) * val
    return out


def ellipsoid_added_mass(semi_axes, density: float) -> tuple[np.ndarray, np.ndarray]:
    """Added mass of an ellipsoid in a fluid of ``density`` (kg/m^3) at rest, body frame (its axes), about its
    centre: ``(A, D)``, diagonal float64 [3, 3] in kg and kg m^2 (Lamb 1932, section 373):

    ``A_x = rho V alpha0 / (2 - alpha0)``;
    ``D_x = rho V / 5 (b^2 - c^2)^2 (gamma0 - beta0) / (2 (b^2 - c^2) + (b^2 + c^2) (beta0 - gamma0))``;
    cyclically, ``V = 4/3 pi a b c`` (0 about an axis of revolution)."""
    s = np.asarray(semi_axes, dtype=np.float64)
    alpha = lamb_coefficients(s)
    rho_v = float(density) * 4.0 / 3.0 * math.pi * float(np.prod(s))
    trans = rho_v * alpha / (2.0 - alpha)
    rot = np.zeros(3)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        b2, c2 = s[j] ** 2, s[k] ** 2
        diff = b2 - c2
        if abs(diff) <= 1e-12 * (b2 + c2):
            continue  # an axis of revolution: no fluid moves
        rot[i] = rho_v / 5.0 * diff**2 * (alpha[k] - alpha[j]) / (2.0 * diff + (b2 + c2) * (alpha[j] - alpha[k]))
    return np.diag(trans), np.diag(rot)


def box_added_mass(size, density: float) -> tuple[np.ndarray, np.ndarray]:
    """Added mass of a box of full sides ``size`` (m): its equivalent ellipsoid's, semi-axes ``size / sqrt(pi)``
    (see :data:`BOX_SCALE`; a plate's approximation, thick boxes are underestimated: docs/design/added_mass.md)."""
    return ellipsoid_added_mass(BOX_SCALE * np.asarray(size, dtype=np.float64), density)


def body_added_mass(shape: str, size, density: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, D)`` of a scene body: ``"box"`` (full sides ``size``) or ``"ellipsoid"`` (semi-axes ``size``)."""
    if shape == "box":
        return box_added_mass(size, density)
    if shape == "ellipsoid":
        return ellipsoid_added_mass(size, density)
    raise ValueError(f"no added-mass tensor for shape {shape!r}")


def integrate_bodies_added_mass(model, state_in, state_out, dt: float, *, record: bool, mask=None):
    """The unconstrained step with each body's effective 3x3 mass and inertia (model with added mass); with
    ``record`` the launch is returned, not run; with ``mask`` (int32 [copies], the copies, then -1:
    ``ImpactSplit.copy_list``) only the listed copies' bodies."""
    from .kernels import impacts as impact_kernels  # the masked variant: compiled only where refined impacts run

    kernel = kernels.integrate_bodies_added_mass if mask is None else impact_kernels.integrate_bodies_added_mass_masked
    return wp.launch(
        kernel,
        dim=model.body_count,
        inputs=[
            state_in.body_q,
            state_in.body_qd,
            state_in.body_f,
            model.body_com,
            model.body_mass,
            model.body_inertia,
            model.body_eff_inv_mass,
            model.body_eff_inv_inertia,
            wp.vec3(*model.gravity),
            float(dt),
            placeholder(wp.int32, model.device) if mask is None else mask,
            model.bodies_per_copy,
        ],
        outputs=[state_out.body_q, state_out.body_qd],
        device=model.device,
        record_cmd=record,
    )


def eval_added_mass_forces(
    model, body_q, body_qd, body_f, *, current=(0.0, 0.0, 0.0), mask=None, record: bool = False
):
    """Adds the Kirchhoff and Munk terms of every body at the twist ``body_qd`` (relative to the water's uniform
    ``current``, m/s) to ``body_f``; with ``record`` returns the launch; with ``mask`` (int32 [copies], the copies,
    then -1: ``ImpactSplit.copy_list``) only the listed copies' bodies."""
    from .kernels import impacts as impact_kernels  # the masked variant: compiled only where refined impacts run

    kernel = kernels.eval_added_mass_forces if mask is None else impact_kernels.eval_added_mass_forces_masked
    return wp.launch(
        kernel,
        dim=model.body_count,
        inputs=[
            body_q, body_qd, model.body_added_mass, model.body_added_inertia, wp.vec3(*[float(c) for c in current]),
            placeholder(wp.int32, model.device) if mask is None else mask, model.bodies_per_copy,
        ],
        outputs=[body_f],
        device=model.device,
        record_cmd=record,
    )


def explicit_added_mass_term(model, added_mass, dt: float):
    """The rejected explicit alternative as a force term (``PhysicsStep.force_terms``) for a model built WITHOUT
    added mass: ``-(A, D)`` times the last step's acceleration, with ``added_mass`` one copy's ``(A, D)`` per body
    (body frame). Unstable once ``A`` exceeds the body's mass; kept for the demonstration in the tests."""
    per_copy = len(added_mass)
    if per_copy != model.bodies_per_copy:
        raise ValueError(f"added_mass: {per_copy} bodies given, the model has {model.bodies_per_copy} per copy")
    trans = np.tile(np.array([a for a, _ in added_mass], dtype=np.float32), (model.copies, 1, 1))
    rot = np.tile(np.array([d for _, d in added_mass], dtype=np.float32), (model.copies, 1, 1))
    a_arr = wp.array(trans, dtype=wp.mat33, device=model.device)
    d_arr = wp.array(rot, dtype=wp.mat33, device=model.device)

    def term(state):
        wp.launch(
            kernels.eval_added_mass_explicit,
            dim=model.body_count,
            inputs=[state.body_q, state.body_qd, state.body_qd_prev, a_arr, d_arr, float(dt)],
            outputs=[state.body_f],
            device=model.device,
        )

    return term
