"""One-entry arrays for kernel arguments that the launched variant never reads (the Jacobian of an explicit-drag water
kernel, the mask of an unmasked one, the per-body kick lengths of a step of equal kicks): one array per dtype and
device, made once and shared, so a launch never allocates one."""

from __future__ import annotations

import warp as wp

__all__ = ["placeholder"]

_ARRAYS: dict = {}


def placeholder(dtype, device) -> wp.array:
    """A cached one-entry zero array of ``dtype`` on ``device`` (never to be read or written by the kernel given it)."""
    key = (dtype, str(device))
    if key not in _ARRAYS:
        _ARRAYS[key] = wp.zeros(1, dtype=dtype, device=device)
    return _ARRAYS[key]
