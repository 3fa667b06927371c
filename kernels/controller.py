"""The recurrent controller (paper eqs 11-12) for N networks at once, and the assembly of its inputs.

Genome layout (``warp_animats.network``): per hidden neuron j a chromosome ``[u_0j..u_(I-1)j | v_0j..v_(H-1)j |
w_j0..w_j(O-1) | theta_j]`` of length ``C = I + H + O + 1``; after the H chromosomes, the O output thresholds phi.
"""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})

INPUT_EYE_ANGLE = wp.constant(0)
INPUT_EYE_INTENSITY = wp.constant(1)
INPUT_HINGE = wp.constant(2)


@wp.func
def sigmoid(a: float):
    # tanh form: no overflow of exp for large |a|
    return 0.5 * (1.0 + wp.tanh(0.5 * a))


@wp.kernel
def eval_inputs(
    eye_angle: wp.array(dtype=float),
    eye_intensity: wp.array(dtype=float),
    hinge_q: wp.array(dtype=float),
    input_kind: wp.array(dtype=wp.int32),
    input_source: wp.array(dtype=wp.int32),
    input_offset: wp.array(dtype=float),
    input_scale: wp.array(dtype=float),
    eyes_per_copy: int,
    hinges_per_copy: int,
    # outputs
    sensors: wp.array(dtype=float, ndim=2),
    x: wp.array(dtype=float, ndim=2),
):
    """Network input ``i`` of copy ``n``: raw reading into ``sensors[n, i]``, scaled ``(raw - offset) * scale``."""
    n, i = wp.tid()
    kind = input_kind[i]
    src = input_source[i]
    raw = float(0.0)
    if kind == INPUT_EYE_ANGLE:
        raw = eye_angle[n * eyes_per_copy + src]
    elif kind == INPUT_EYE_INTENSITY:
        raw = eye_intensity[n * eyes_per_copy + src]
    else:
        raw = hinge_q[n * hinges_per_copy + src]
    sensors[n, i] = raw
    x[n, i] = (raw - input_offset[i]) * input_scale[i]


@wp.kernel
def eval_network(
    genome: wp.array(dtype=float, ndim=2),
    x: wp.array(dtype=float, ndim=2),
    n_inputs: int,
    n_hidden: int,
    n_outputs: int,
    # outputs
    hidden: wp.array(dtype=float, ndim=2),
    hidden_next: wp.array(dtype=float, ndim=2),
    command: wp.array(dtype=float),
):
    """One control step of network ``n``: hidden state ``y(t)`` from ``x(t)`` and ``y(t-1)``, outputs ``z(t)``."""
    n = wp.tid()
    c = n_inputs + n_hidden + n_outputs + 1
    for j in range(n_hidden):
        base = j * c
        a = -genome[n, base + c - 1]
        for i in range(n_inputs):
            a += genome[n, base + i] * x[n, i]
        for k in range(n_hidden):
            a += genome[n, base + n_inputs + k] * hidden[n, k]
        hidden_next[n, j] = sigmoid(a)
    phi = n_hidden * c
    for k in range(n_outputs):
        a = -genome[n, phi + k]
        for j in range(n_hidden):
            a += genome[n, j * c + n_inputs + n_hidden + k] * hidden_next[n, j]
        command[n * n_outputs + k] = sigmoid(a)
    for j in range(n_hidden):
        hidden[n, j] = hidden_next[n, j]
