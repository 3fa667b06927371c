"""Double-pole balancing (Wieland 1991) episodes, one thread per episode, the whole episode loop in the kernel.

Float64 throughout, the same arithmetic as ``warp_animats.benchmarks.double_pole`` (two RK4 steps of 0.01 s per
network step, force ``(2 out - 1) 10 N``). Network forms: 0 = the paper's three-layer network (genome layout of
``warp_animats.network``), 1 = ESP 3.0's fully recurrent network (unit ``j``: ``I`` input weights, bias input 0.5
last among the inputs, then ``H`` recurrent weights; unit 0's activation is the output; ``relax`` synchronous passes
per step). An episode stops at the first state beyond 2.4 m or 36 degrees (NaN counts as beyond).
"""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})

vec6d = wp.types.vector(length=6, dtype=wp.float64)
vec7d = wp.types.vector(length=7, dtype=wp.float64)

GRAVITY = wp.constant(wp.float64(-9.8))
CART_MASS = wp.constant(wp.float64(1.0))
MASS_1 = wp.constant(wp.float64(0.1))
MASS_2 = wp.constant(wp.float64(0.01))
HALF_1 = wp.constant(wp.float64(0.5))
HALF_2 = wp.constant(wp.float64(0.05))
FRICTION = wp.constant(wp.float64(2.0e-6))
FORCE_MAG = wp.constant(wp.float64(10.0))
DT = wp.constant(wp.float64(0.01))
TRACK = wp.constant(wp.float64(2.4))
ANGLE = wp.constant(wp.float64(0.628329))
RING = wp.constant(100)
SCALE_X = wp.constant(wp.float64(4.8))  # module constants: an inline wp.float64(4.8) is compiled as a float32 literal
SCALE_ANGLE = wp.constant(wp.float64(0.52))
SCALE_V = wp.constant(wp.float64(2.0))
BIAS = wp.constant(wp.float64(0.5))


@wp.func
def sigmoid64(a: wp.float64):
    return wp.float64(0.5) * (wp.float64(1.0) + wp.tanh(wp.float64(0.5) * a))


@wp.func
def derivatives(s: vec6d, force: wp.float64):
    c1 = wp.cos(s[2])
    c2 = wp.cos(s[4])
    g1 = GRAVITY * wp.sin(s[2])
    g2 = GRAVITY * wp.sin(s[4])
    ml1 = HALF_1 * MASS_1
    ml2 = HALF_2 * MASS_2
    t1 = FRICTION * s[3] / ml1
    t2 = FRICTION * s[5] / ml2
    acc = wp.float64(0.0) + (ml1 * s[3] * s[3] * (g1 / GRAVITY) + wp.float64(0.75) * MASS_1 * c1 * (t1 + g1))
    acc = acc + (ml2 * s[5] * s[5] * (g2 / GRAVITY) + wp.float64(0.75) * MASS_2 * c2 * (t2 + g2))
    masses = wp.float64(0.0) + MASS_1 * (wp.float64(1.0) - wp.float64(0.75) * c1 * c1)
    masses = masses + MASS_2 * (wp.float64(1.0) - wp.float64(0.75) * c2 * c2)
    xacc = (force + acc) / (masses + CART_MASS)
    a1 = wp.float64(-0.75) * (xacc * c1 + g1 + t1) / HALF_1
    a2 = wp.float64(-0.75) * (xacc * c2 + g2 + t2) / HALF_2
    return vec6d(s[1], xacc, s[3], a1, s[5], a2)


@wp.func
def rk4(s: vec6d, force: wp.float64):
    half = wp.float64(0.5) * DT
    k1 = derivatives(s, force)
    k2 = derivatives(s + half * k1, force)
    k3 = derivatives(s + half * k2, force)
    k4 = derivatives(s + DT * k3, force)
    return s + (DT / wp.float64(6.0)) * (k1 + k4 + wp.float64(2.0) * (k2 + k3))


@wp.func
def observe(s: vec6d, velocities: int):
    # scaled observations x/4.8, dx/2, th1/0.52, dth1/2, th2/0.52, dth2/2 (positions only without velocities), bias 0.5
    if velocities != 0:
        return vec7d(
            s[0] / SCALE_X, s[1] / SCALE_V, s[2] / SCALE_ANGLE, s[3] / SCALE_V, s[4] / SCALE_ANGLE, s[5] / SCALE_V, BIAS
        )
    return vec7d(s[0] / SCALE_X, s[2] / SCALE_ANGLE, s[4] / SCALE_ANGLE, BIAS, BIAS, BIAS, BIAS)


@wp.kernel
def eval_double_pole(
    genomes: wp.array(dtype=wp.float64, ndim=2),
    starts: wp.array(dtype=vec6d),
    form: int,
    n_inputs: int,
    n_hidden: int,
    relax: int,
    velocities: int,
    max_steps: int,
    n_trace: int,
    # outputs
    act: wp.array(dtype=wp.float64, ndim=2),
    act_next: wp.array(dtype=wp.float64, ndim=2),
    ring: wp.array(dtype=wp.float64, ndim=2),
    balanced: wp.array(dtype=wp.int32),
    jiggle: wp.array(dtype=wp.float64),
    trace: wp.array(dtype=vec6d, ndim=2),
):
    """Episode ``n``: balanced steps, the jiggle sum of the last 100 balanced states, the first ``n_trace`` states;
    ``act``/``act_next``/``ring`` are per-episode scratch ([N, H], [N, H], [N, 100], zero on entry)."""
    n = wp.tid()
    s = starts[n]
    c3 = n_inputs + n_hidden + 2  # three-layer chromosome with one output
    cf = n_inputs + n_hidden  # fully recurrent chromosome
    t = int(0)
    alive = int(1)
    while alive != 0 and t < max_steps:
        out = wp.float64(0.5)
        x = observe(s, velocities)
        if form == 0:
            for j in range(n_hidden):
                base = j * c3
                a = -genomes[n, base + c3 - 1]
                for i in range(n_inputs):
                    a += genomes[n, base + i] * x[i]
                for k in range(n_hidden):
                    a += genomes[n, base + n_inputs + k] * act[n, k]
                act_next[n, j] = sigmoid64(a)
            z = -genomes[n, n_hidden * c3]
            for j in range(n_hidden):
                act[n, j] = act_next[n, j]
                z += genomes[n, j * c3 + n_inputs + n_hidden] * act[n, j]
            out = sigmoid64(z)
        else:
            for _r in range(relax):
                for j in range(n_hidden):
                    base = j * cf
                    a = wp.float64(0.0)
                    for i in range(n_inputs):
                        a += genomes[n, base + i] * x[i]
                    for k in range(n_hidden):
                        a += genomes[n, base + n_inputs + k] * act[n, k]
                    act_next[n, j] = sigmoid64(a)
                for j in range(n_hidden):
                    act[n, j] = act_next[n, j]
            out = act[n, 0]
        force = (out - wp.float64(0.5)) * (wp.float64(2.0) * FORCE_MAG)
        s = rk4(rk4(s, force), force)
        if t < n_trace:
            trace[n, t] = s
        ok = wp.abs(s[0]) <= TRACK and wp.abs(s[2]) <= ANGLE and wp.abs(s[4]) <= ANGLE
        if ok:
            ring[n, t % RING] = wp.abs(s[0]) + wp.abs(s[1]) + wp.abs(s[2]) + wp.abs(s[3])
            t += 1
        else:
            alive = 0
    balanced[n] = wp.int32(t)
    total = wp.float64(0.0)
    for k in range(RING):
        total += ring[n, k]
    jiggle[n] = total
