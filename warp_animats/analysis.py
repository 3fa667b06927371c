"""Measures of a recorded rollout: how far and how fast an animat swims, how much its body oscillates, how a frog
strokes. Computed from numpy containers only (:class:`~warp_animats.recording.Recording` and
:class:`~warp_animats.recording.AnimatGeometry`), so they need no simulator.

Conventions shared by every measure:

* Time ``t_k`` (s) are the recording's samples, ``k = 0..T-1``, one per control step, the first at ``t_0 = 0``.
* The **steady window** is ``t_k >= t_0 + transient`` (default :data:`TRANSIENT_SECONDS` = 2 s): the start-up
  transient, when the animat accelerates from rest, is left out of every oscillation and stroke measure.
* **Detrending** subtracts the least-squares line ``a + b t`` of a signal over the steady window, so a steady turn
  (a heading that drifts) or a slowly drifting joint offset does not count as oscillation.
* The **amplitude** of a signal is half its 5-95 percentile range after detrending,
  ``A = (P95(x~) - P5(x~)) / 2``. It ignores the odd spike, and for a sine ``A0 sin(2 pi f t)`` it gives
  ``A0 sin(0.45 pi) = 0.988 A0``.
* The **dominant frequency** of one or more signals is the peak of their averaged power spectrum:
  each signal is detrended, multiplied by a Hann window and zero-padded to at least 16 times its length,
  ``P(f) = mean_j |FFT(w x~_j)(f)|^2``; the peak is searched above ``1 / window`` (at least one full cycle in the
  window), and refined by a parabola through the three bins around it.
* **Angles** are radians inside the recording; the measures report degrees (keys ending in ``_deg``).

The plate angles are the paper's Fig. 13 quantity: the heading of each plate's x axis in the horizontal plane,
measured from the line from the start (``geometry.start``) to the light (``geometry.light``), wrapped to
``(-pi, pi]`` and unwrapped over time.
"""

from __future__ import annotations

import math

import numpy as np

from .recording import AnimatGeometry, Recording

#: Start-up transient left out of oscillation and stroke measures, s.
TRANSIENT_SECONDS = 2.0
#: A swim succeeds when the final distance to the light is below this fraction of the start distance.
SUCCESS_FRACTION = 0.25
#: The frog's left-leg joints, proximal to distal (the right leg mirrors them).
FROG_LEG_JOINTS = ("hip_l", "knee_l", "ankle_l", "toe_l")
#: A leg counts as aligned (stretched) while every joint is within this angle of 0, deg.
ALIGNED_DEG = 15.0
#: A joint counts as moving (folding or extending) while its angular speed exceeds this, deg/s.
MOVING_DEG_PER_S = 5.0
#: Zero padding of the spectra: the FFT length is at least this many times the signal length.
FFT_PADDING = 16


# ----------------------------------------------------------------------------------------------------------------------
# signal helpers


def steady_mask(time: np.ndarray, transient: float = TRANSIENT_SECONDS) -> np.ndarray:
    """Samples in the steady window ``t >= t_0 + transient`` (bool [T]); at least two samples are kept."""
    t = np.asarray(time, dtype=np.float64)
    mask = t >= t[0] + transient - 1e-9
    if mask.sum() < 2:
        raise ValueError(
            f"the recording lasts {t[-1] - t[0]:.3g} s: nothing is left after a transient of {transient:.3g} s"
        )
    return mask


def detrend(time: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """``signal`` [T, ...] minus its least-squares line ``a + b t`` (per column)."""
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(signal, dtype=np.float64)
    flat = x.reshape(x.shape[0], -1)
    design = np.stack([np.ones_like(t), t - t.mean()], axis=1)
    coef, *_ = np.linalg.lstsq(design, flat, rcond=None)
    return (flat - design @ coef).reshape(x.shape)


def amplitude(time: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """Half the 5-95 percentile range of the detrended ``signal`` [T, ...], per column (shape ``signal[0]``)."""
    x = detrend(time, signal)
    lo, hi = np.percentile(x, [5.0, 95.0], axis=0)
    return 0.5 * (hi - lo)


def power_spectrum(time: np.ndarray, signals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Averaged power spectrum of the detrended, Hann-windowed, zero-padded ``signals`` [T] or [T, K].

    Returns:
        ``(frequencies, power)``, both [F]; frequencies in Hz.
    """
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(signals, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    x = detrend(t, x.reshape(x.shape[0], -1))
    n = x.shape[0]
    dt = float(np.median(np.diff(t)))
    n_fft = 1 << int(math.ceil(math.log2(FFT_PADDING * n)))
    window = np.hanning(n)[:, None]
    spectrum = np.fft.rfft(window * x, n=n_fft, axis=0)
    power = np.mean(np.abs(spectrum) ** 2, axis=1)
    return np.fft.rfftfreq(n_fft, d=dt), power


def dominant_frequency(time: np.ndarray, signals: np.ndarray) -> float:
    """Peak frequency (Hz) of the averaged power spectrum (see the module docstring); NaN for flat signals."""
    t = np.asarray(time, dtype=np.float64)
    freq, power = power_spectrum(t, signals)
    duration = float(t[-1] - t[0])
    allowed = freq >= 1.0 / max(duration, 1e-12)
    if not allowed.any() or not np.isfinite(power).all() or power[allowed].max() <= 1e-24:
        return math.nan
    k = int(np.flatnonzero(allowed)[np.argmax(power[allowed])])
    if 0 < k < freq.shape[0] - 1:  # parabola through the log power of the peak and its neighbours
        a, b, c = np.log(np.maximum(power[k - 1 : k + 2], 1e-300))
        denom = a - 2.0 * b + c
        shift = 0.5 * (a - c) / denom if denom < 0.0 else 0.0
        return float(freq[k] + np.clip(shift, -0.5, 0.5) * (freq[1] - freq[0]))
    return float(freq[k])


def phase_lead(time: np.ndarray, a: np.ndarray, b: np.ndarray, frequency: float) -> float:
    """Phase by which signal ``a`` leads signal ``b`` at ``frequency`` (Hz), rad in ``(-pi, pi]``.

    With ``X(f) = sum_k w_k x~_k exp(-2 pi i f t_k)`` (detrended, Hann window ``w``) the lead is
    ``arg(X_a(f) conj(X_b(f)))``: for ``a = sin(2 pi f t + phi)`` and ``b = sin(2 pi f t)`` it is ``phi``, so a
    positive lead means ``a`` reaches its peak earlier in the cycle. NaN if ``frequency`` is not finite.
    """
    if not math.isfinite(frequency):
        return math.nan
    t = np.asarray(time, dtype=np.float64)
    x = detrend(t, np.stack([np.asarray(a, np.float64), np.asarray(b, np.float64)], axis=1))
    basis = np.hanning(t.shape[0]) * np.exp(-2j * np.pi * frequency * (t - t[0]))
    xa, xb = basis @ x[:, 0], basis @ x[:, 1]
    return float(np.angle(xa * np.conj(xb)))


def yaw_of_bodies(body_q: np.ndarray) -> np.ndarray:
    """Heading (rad) of each body's x axis in the horizontal (x-y) plane, ``atan2`` of the axis' y and x parts.

    Args:
        body_q: Transforms ``[..., 7]`` (position, quaternion x, y, z, w).

    Returns:
        Headings ``[...]`` in ``(-pi, pi]`` (not unwrapped).
    """
    q = np.asarray(body_q, dtype=np.float64)[..., 3:]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (y * y + z * z))


def line_heading(geometry: AnimatGeometry) -> float:
    """Heading (rad) of the start-light line in the horizontal plane."""
    d = np.asarray(geometry.light, dtype=np.float64)[:2] - np.asarray(geometry.start, dtype=np.float64)[:2]
    return math.atan2(float(d[1]), float(d[0]))


def plate_angles(geometry: AnimatGeometry, recording: Recording, *, index: int = 0) -> np.ndarray:
    """Each body's yaw against the start-light line (the paper's Fig. 13), rad [T, B], unwrapped over time.

    ``psi_b(t) = unwrap(wrap(yaw_b(t) - heading(light - start)))`` with ``yaw_b`` from :func:`yaw_of_bodies`.
    """
    yaw = yaw_of_bodies(np.asarray(recording.body_q)[:, index]) - line_heading(geometry)
    yaw = (yaw + np.pi) % (2.0 * np.pi) - np.pi
    return np.unwrap(yaw, axis=0)


def _hinge_index(geometry: AnimatGeometry, name: str) -> int:
    try:
        return list(geometry.hinge_names).index(name)
    except ValueError:
        raise ValueError(f"the animat '{geometry.scene}' has no hinge {name!r} (hinges: {geometry.hinge_names})")


# ----------------------------------------------------------------------------------------------------------------------
# measures


def swim_measures(
    geometry: AnimatGeometry, recording: Recording, *, index: int = 0, success_fraction: float = SUCCESS_FRACTION
) -> dict:
    """How far and how fast the animat swims toward the light.

    With ``D(t)`` the distance from the tracked point to the light and ``T = t_end - t_0`` the episode length:

    * ``start_distance`` ``D_0``, ``final_distance`` ``D_T``, ``min_distance`` ``min_t D(t)`` (m);
    * ``final_fraction = D_T / D_0`` (0: at the light, 1: no progress, > 1: away from it);
    * ``mean_speed = (D_0 - D_T) / T`` (m/s, positive toward the light);
    * ``progress_along_line``: displacement of the tracked point projected on the unit start-light vector (m);
    * ``mean_distance``: mean of ``D(t_k)`` over ``k = 1..T-1``, which is the fitness (paper eq. 13) divided by
      the number of control steps (m);
    * ``success``: ``final_fraction < success_fraction`` (stated as ``success_fraction``);
    * ``fitness``: the recorded fitness ``sum_k D(t_k)``.
    """
    t = np.asarray(recording.time, dtype=np.float64)
    d = np.asarray(recording.distance, dtype=np.float64)[:, index]
    pos = np.asarray(recording.position, dtype=np.float64)[:, index]
    d0, dt_ = float(d[0]), float(d[-1])
    duration = float(t[-1] - t[0])
    line = np.asarray(geometry.light, dtype=np.float64) - np.asarray(geometry.start, dtype=np.float64)
    unit = line / max(float(np.linalg.norm(line)), 1e-300)
    fraction = dt_ / d0 if d0 > 0 else math.nan
    return {
        "start_distance": d0,
        "final_distance": dt_,
        "min_distance": float(np.min(d)),
        "final_fraction": fraction,
        "mean_speed": (d0 - dt_) / duration if duration > 0 else math.nan,
        "progress_along_line": float((pos[-1] - pos[0]) @ unit),
        "mean_distance": float(np.mean(d[1:])) if d.shape[0] > 1 else d0,
        "success": bool(fraction < success_fraction),
        "success_fraction": float(success_fraction),
        "fitness": float(np.asarray(recording.fitness)[index]),
        "duration": duration,
    }


def oscillation_measures(
    geometry: AnimatGeometry, recording: Recording, *, index: int = 0, transient: float = TRANSIENT_SECONDS
) -> dict:
    """How much the body oscillates in the steady window, and how fast.

    * ``plate_amplitude_deg`` [B]: amplitude (module docstring) of each body's angle against the start-light line
      (:func:`plate_angles`); ``body_amplitude_deg``: their mean over the bodies (the claim's "body oscillation");
      ``tail_amplitude_deg``: the last body's;
    * ``hinge_amplitude_deg`` [H]: amplitude of each hinge angle; ``hinge_amplitude_mean_deg``: their mean;
    * ``frequency_hz``: dominant frequency of the hinge angles (averaged spectrum), NaN without hinges;
    * ``heading_drift_deg_per_s``: slope of the mean plate angle (a steady turn, removed by the detrending).
    """
    t_all = np.asarray(recording.time, dtype=np.float64)
    mask = steady_mask(t_all, transient)
    t = t_all[mask]
    yaw = plate_angles(geometry, recording, index=index)[mask]
    hinge = np.asarray(recording.hinge_q, dtype=np.float64)[:, index][mask]
    plate_amp = np.degrees(amplitude(t, yaw))
    nh = hinge.shape[1]
    hinge_amp = np.degrees(amplitude(t, hinge)) if nh else np.zeros(0)
    mean_yaw = yaw.mean(axis=1)
    drift = float(np.polyfit(t, np.degrees(mean_yaw), 1)[0])
    return {
        "transient_s": float(transient),
        "window_s": float(t[-1] - t[0]),
        "plate_names": [b.name for b in geometry.bodies],
        "plate_amplitude_deg": plate_amp.tolist(),
        "body_amplitude_deg": float(plate_amp.mean()),
        "tail_amplitude_deg": float(plate_amp[-1]),
        "hinge_names": list(geometry.hinge_names),
        "hinge_amplitude_deg": hinge_amp.tolist(),
        "hinge_amplitude_mean_deg": float(hinge_amp.mean()) if nh else math.nan,
        "frequency_hz": dominant_frequency(t, hinge) if nh else math.nan,
        "heading_drift_deg_per_s": drift,
    }


def frog_measures(
    geometry: AnimatGeometry,
    recording: Recording,
    *,
    index: int = 0,
    joints: tuple[str, ...] = FROG_LEG_JOINTS,
    transient: float = TRANSIENT_SECONDS,
    aligned_deg: float = ALIGNED_DEG,
    moving_deg_per_s: float = MOVING_DEG_PER_S,
) -> dict:
    """The frog's stroke, from the angles ``theta_j(t)`` of one leg's joints (flexion positive, 0 = stretched).

    Over the steady window (length ``W``), with ``[lo_j, hi_j]`` the joint limits:

    * per joint (``joints``, in order): ``min_deg``, ``max_deg``; ``range_fraction = (max - min) / (hi - lo)``,
      the share of the movable range used; ``fold_fraction = max / hi``, how close it comes to its folded limit;
    * ``stroke_frequency_hz`` ``f``: dominant frequency of the knee angle (the second joint);
      ``stroke_period_s = 1 / f``; ``strokes = f W``;
    * ``window_progress`` ``= D(t_start) - D(t_end)`` over the window (m, toward the light);
      ``distance_per_stroke = window_progress / strokes`` (m);
    * ``fold_time_fraction`` / ``extend_time_fraction`` / ``hold_time_fraction``: share of the window in which
      the knee flexes (``dtheta/dt > moving_deg_per_s``), extends (``< -moving_deg_per_s``) or holds still;
      ``fold_share_of_motion = fold / (fold + extend)`` (0.5: folding takes as long as extending);
    * ``hip_lead_knee_deg``: phase by which the hip leads the knee at ``f`` (:func:`phase_lead`);
    * ``alignment_deg = min_t max_j |theta_j(t)|``: how close all joints get to 0 at the same instant;
      ``alignment_per_stroke_deg``: the median over whole stroke periods of that minimum within each period;
      ``aligned_time_fraction``: share of the window with ``max_j |theta_j| < aligned_deg``;
    * ``fold_depth = max_t min_j theta_j(t) / hi_j``: how far all joints fold at the same instant (1: every joint
      at its folded limit together).
    """
    t_all = np.asarray(recording.time, dtype=np.float64)
    mask = steady_mask(t_all, transient)
    t = t_all[mask]
    cols = [_hinge_index(geometry, j) for j in joints]
    theta = np.degrees(np.asarray(recording.hinge_q, dtype=np.float64)[:, index][:, cols][mask])  # [T, J]
    limits = np.degrees(np.asarray(geometry.hinge_limits, dtype=np.float64).reshape(-1, 2)[cols])
    lo, hi = limits[:, 0], limits[:, 1]
    window = float(t[-1] - t[0])
    tmin, tmax = theta.min(axis=0), theta.max(axis=0)
    per_joint = {
        name: {
            "min_deg": float(tmin[j]),
            "max_deg": float(tmax[j]),
            "limits_deg": [float(lo[j]), float(hi[j])],
            "range_fraction": float((tmax[j] - tmin[j]) / (hi[j] - lo[j])),
            "fold_fraction": float(tmax[j] / hi[j]) if hi[j] > 0 else math.nan,
        }
        for j, name in enumerate(joints)
    }
    knee = theta[:, 1] if theta.shape[1] > 1 else theta[:, 0]
    f = dominant_frequency(t, knee)
    strokes = f * window if math.isfinite(f) else math.nan
    d = np.asarray(recording.distance, dtype=np.float64)[:, index][mask]
    progress = float(d[0] - d[-1])
    rate = np.gradient(knee, t)
    fold = float(np.mean(rate > moving_deg_per_s))
    extend = float(np.mean(rate < -moving_deg_per_s))
    worst = np.abs(theta).max(axis=1)  # [T]: the joint farthest from straight
    per_stroke = math.nan
    if math.isfinite(f) and f > 0:
        edges = t[0] + np.arange(0.0, window + 1e-9, 1.0 / f)
        mins = [worst[(t >= a) & (t < b)].min() for a, b in zip(edges[:-1], edges[1:]) if np.any((t >= a) & (t < b))]
        per_stroke = float(np.median(mins)) if mins else math.nan
    hip = theta[:, 0]
    lead = phase_lead(t, hip, knee, f) if theta.shape[1] > 1 else math.nan
    return {
        "transient_s": float(transient),
        "window_s": window,
        "joints": per_joint,
        "range_fraction_mean": float(np.mean([v["range_fraction"] for v in per_joint.values()])),
        "stroke_frequency_hz": f,
        "stroke_period_s": 1.0 / f if math.isfinite(f) and f > 0 else math.nan,
        "strokes": strokes,
        "window_progress": progress,
        "distance_per_stroke": progress / strokes if math.isfinite(strokes) and strokes > 0 else math.nan,
        "fold_time_fraction": fold,
        "extend_time_fraction": extend,
        "hold_time_fraction": 1.0 - fold - extend,
        "fold_share_of_motion": fold / (fold + extend) if fold + extend > 0 else math.nan,
        "hip_lead_knee_deg": math.degrees(lead) if math.isfinite(lead) else math.nan,
        "alignment_deg": float(worst.min()),
        "alignment_per_stroke_deg": per_stroke,
        "aligned_time_fraction": float(np.mean(worst < aligned_deg)),
        "aligned_deg": float(aligned_deg),
        "fold_depth": float(np.max(np.min(theta / hi[None, :], axis=1))),
        "moving_deg_per_s": float(moving_deg_per_s),
    }
