"""The substeps of refined impacts (``physics/impacts.py``) give each thread of a per-body kernel a body of one of the
copies listed in ``copy_list`` (the copies that split, then -1): :func:`listed_body` maps the thread to it."""

import warp as wp

# forward only: nothing differentiates the simulation, and the adjoints would double the compile time
wp.set_module_options({"enable_backward": False})


@wp.func
def listed_body(copy_list: wp.array(dtype=wp.int32), b: int, bodies_per_copy: int):
    """Thread ``b``'s body: body ``b % bodies_per_copy`` of copy ``copy_list[b // bodies_per_copy]``; -1 where that
    entry is -1 (no copy: the thread does nothing)."""
    listed = copy_list[b // bodies_per_copy]
    body = int(-1)
    if listed >= 0:
        body = listed * bodies_per_copy + b % bodies_per_copy
    return body
