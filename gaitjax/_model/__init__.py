"""The body and the camera: what every later stage measures in.

``body``: the 14 joints, 17 segments, labels F/R/D and the rigid head model; ``camera``: the
pinhole camera and its intrinsics as a JAX pytree.
"""
