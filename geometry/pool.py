"""Water standing in the lowest corner of a mounted trihedral (issue 24, ``--pool-mm``).

The reflector frame is the world frame of the mounted reflector (CONVENTIONS.md: the pose
rotates the reflector about its apex), with +z up. Water poured into the corner settles under
a level surface z = z_apex + H. It stands only where the corner is a cup: every edge of the
trihedral must rise from the apex (e_i·ẑ > 0), else it runs off over the open side. The
wetted region is then the tetrahedron between the apex and the level triangle whose corners
lie on the three edges, at t_i = H / (e_i·ẑ) from the apex, which must stay within the legs.

The solver sees the level surface as a facet of its own carrying a water half-space (water
deeper than its penetration depth, about 0.3 mm at 77 GHz; :mod:`rcs_solver.layers`
``halfspace``); the submerged parts of the plates lie below it, out of every ray's reach from
the radar.
"""

from __future__ import annotations

import numpy as np

from geometry.errors import InputError

#: Largest pool depth accepted (m): beyond a few centimetres the "film" is a bucket.
MAX_POOL_M = 0.05
#: Smallest rise of an edge (e_i·ẑ) for water to stand: a nearly level edge spills it.
MIN_EDGE_RISE = 1e-3


def pool_triangle(target, depth_m: float, parameter: str = "--pool-mm") -> np.ndarray:
    """(3, 3) vertices (m) of the level water surface ``depth_m`` above the apex of the
    trihedral ``target`` (:class:`geometry.targets.Trihedral`, its pose included), wound so
    that its normal points up (+z). Refused with :class:`InputError`: a depth outside
    (0, :data:`MAX_POOL_M`], a target that is no trihedral, a pose that leaves the corner open
    downhill (the water runs off), a pool that would reach beyond the legs."""
    depth = float(depth_m)
    if not (np.isfinite(depth) and 0.0 < depth <= MAX_POOL_M):
        raise InputError(parameter, f"must be a depth within (0, {MAX_POOL_M * 1e3:g}] mm",
                         depth * 1e3)
    if not hasattr(target, "edges") or not hasattr(target, "legs_m"):
        raise InputError(parameter, "applies to a generated trihedral (--target trihedral or "
                         "square-trihedral)", type(target).__name__)
    edges = np.asarray(target.edges(), float)
    rise = edges[:, 2]
    if (rise < MIN_EDGE_RISE).any():
        raise InputError(parameter, "needs a pose whose corner is a cup (every edge rising "
                         "from the apex); with this pose water runs off over the open side",
                         f"edge rises {np.round(rise, 3).tolist()}")
    t = depth / rise
    legs = np.asarray(target.legs_m, float)
    if (t > legs).any():
        raise InputError(parameter, "must leave the pool inside the reflector (its surface "
                         "would reach beyond a leg)", depth * 1e3)
    tri = edges * t[:, None]
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    return tri if n[2] > 0 else tri[[0, 2, 1]]
