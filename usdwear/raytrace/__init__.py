"""Ray engine: the only module that touches embree.

``RayScene`` is the one interface every caller (bake, UV lookup, preview) uses, so the engine
can be swapped without touching the kernels.
"""

from usdwear.raytrace.embree import RayHits, RayScene

__all__ = ["RayHits", "RayScene"]
