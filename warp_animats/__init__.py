"""warp_animats: swimming animats with musculoskeletal structure, simulated in batches with NVIDIA Warp."""

__version__ = "0.2.1"
