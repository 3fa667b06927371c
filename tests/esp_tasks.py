"""Plain-numpy benchmark tasks for ESP, vectorized over a batch of genomes.

Every task evaluates genomes [N, G] with :class:`warp_animats.network.RecurrentNetwork` and returns fitness [N]. Each
has a fitness threshold that means "solved" exactly (see the constants), so that it can be ESP's ``target_fitness``.
"""

from __future__ import annotations

import numpy as np

from warp_animats.network import NetworkShape, RecurrentNetwork

XOR_INPUTS = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
XOR_TARGETS = np.array([0.0, 1.0, 1.0, 0.0])
# Fitness = mean squared error over the four patterns (minimized). A wrong pattern (|error| >= 0.5) alone makes the
# MSE >= 0.25 / 4 = 0.0625, so an MSE below 0.06 guarantees that all four are right.
XOR_SOLVED = 0.06


def xor_fitness(genomes: np.ndarray, shape: NetworkShape) -> np.ndarray:
    """XOR of two inputs, one feed-forward step per pattern (minimized; solved when <= :data:`XOR_SOLVED`).

    Needs the hidden layer's nonlinearity: XOR is not linearly separable.

    Args:
        genomes: Flat genomes [N, G] of ``shape`` (2 inputs, 1 output).
        shape: Network shape.

    Returns:
        Fitness [N]: the mean squared error of the output.
    """
    genomes = np.atleast_2d(genomes)
    n = genomes.shape[0]
    # The four patterns are four copies of each network, so one batched step evaluates them all.
    net = RecurrentNetwork(np.repeat(genomes, 4, axis=0), shape)
    z = net.step(np.tile(XOR_INPUTS, (n, 1)))[:, 0].reshape(n, 4)
    return np.mean((z - XOR_TARGETS[None, :]) ** 2, axis=1)


def parity_sequences(n_bits: int) -> np.ndarray:
    """All ``2**n_bits`` bit sequences, [2**n_bits, n_bits] of 0/1."""
    codes = np.arange(2**n_bits)
    return ((codes[:, None] >> np.arange(n_bits)[None, :]) & 1).astype(np.float64)


def parity_solved(n_bits: int) -> float:
    """The fitness above which :func:`temporal_parity_fitness` means every sequence is right.

    With ``K = 2**n_bits`` sequences the fitness is ``correct + 1 - MSE``; all right gives ``> K + 0.75``, one
    mistake ``<= K``.
    """
    return 2**n_bits + 0.5


def temporal_parity_fitness(genomes: np.ndarray, shape: NetworkShape, *, n_bits: int = 3) -> np.ndarray:
    """Parity of a bit sequence presented one bit per step on one input, read from the output at the last step.

    The network sees one bit at a time, so it must carry the running parity in its recurrent hidden state: a
    feed-forward network cannot solve it. Bits are presented as -1/+1. Maximized; solved when
    ``> parity_solved(n_bits)``.

    Args:
        genomes: Flat genomes [N, G] of ``shape`` (1 input, 1 output).
        shape: Network shape.
        n_bits: Sequence length.

    Returns:
        Fitness [N]: sequences whose final output is on the right side of 0.5, plus ``1 - MSE``.
    """
    genomes = np.atleast_2d(genomes)
    n = genomes.shape[0]
    seqs = parity_sequences(n_bits)
    k = seqs.shape[0]
    target = seqs.sum(axis=1) % 2
    net = RecurrentNetwork(np.repeat(genomes, k, axis=0), shape)
    x = np.tile(2.0 * seqs - 1.0, (n, 1))  # [N*K, n_bits]
    for t in range(n_bits):
        z = net.step(x[:, t : t + 1])[:, 0]
    err = np.abs(z.reshape(n, k) - target[None, :])
    return (err < 0.5).sum(axis=1) + 1.0 - np.mean(err**2, axis=1)


# Single pole on a cart, the standard equations (Barto, Sutton & Anderson 1983) with Euler steps of 0.02 s.
POLE_GRAVITY = 9.8
POLE_CART_MASS = 1.0
POLE_MASS = 0.1
POLE_HALF_LENGTH = 0.5
POLE_FORCE = 10.0
POLE_DT = 0.02
POLE_TRACK = 2.4  # failure when |x| > 2.4 m
POLE_ANGLE = 12.0 * np.pi / 180.0  # failure when |theta| > 12 degrees


def pole_balancing_fitness(
    genomes: np.ndarray, shape: NetworkShape, *, max_steps: int = 1000, start: tuple[float, ...] = (0.0, 0.0, 0.05, 0.0)
) -> np.ndarray:
    """Steps the pole stays up (maximized; solved at ``max_steps``), bang-bang force from the network's output.

    Inputs are the scaled state ``(x / 2.4, x_dot / 1.5, theta / 0.21, theta_dot / 2)``; the force is ``+10 N``
    when the output exceeds 0.5 and ``-10 N`` otherwise.

    Args:
        genomes: Flat genomes [N, G] of ``shape`` (4 inputs, 1 output).
        shape: Network shape.
        max_steps: Episode length.
        start: Initial ``(x, x_dot, theta, theta_dot)``.

    Returns:
        Fitness [N] in ``[0, max_steps]``.
    """
    genomes = np.atleast_2d(genomes)
    n = genomes.shape[0]
    net = RecurrentNetwork(genomes, shape)
    s = np.tile(np.asarray(start, dtype=np.float64), (n, 1))
    alive = np.ones(n, dtype=bool)
    steps = np.zeros(n)
    total_mass = POLE_CART_MASS + POLE_MASS
    pole_ml = POLE_MASS * POLE_HALF_LENGTH
    scale = np.array([1.0 / 2.4, 1.0 / 1.5, 1.0 / 0.21, 1.0 / 2.0])
    for _ in range(max_steps):
        z = net.step(s * scale)[:, 0]
        force = np.where(z > 0.5, POLE_FORCE, -POLE_FORCE)
        x, x_dot, th, th_dot = s.T
        cos, sin = np.cos(th), np.sin(th)
        temp = (force + pole_ml * th_dot**2 * sin) / total_mass
        th_acc = (POLE_GRAVITY * sin - cos * temp) / (POLE_HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos**2 / total_mass))
        x_acc = temp - pole_ml * th_acc * cos / total_mass
        s = np.stack(
            [x + POLE_DT * x_dot, x_dot + POLE_DT * x_acc, th + POLE_DT * th_dot, th_dot + POLE_DT * th_acc], 1
        )
        alive &= (np.abs(s[:, 0]) <= POLE_TRACK) & (np.abs(s[:, 2]) <= POLE_ANGLE)
        steps += alive
        if not alive.any():
            break
    return steps
