"""Road profiles z_r(t) for the rig's road piston: displacement, velocity, acceleration.

A road is a named *kind* (a frozen dataclass of its parameters) that maps times
``t`` [s] to ``(z, zd, zdd)``: road displacement [m], velocity [m/s] and
acceleration [m/s²], arrays of the shape of ``t``.  The rig prescribes all three
to the road piston every physics step, so they are analytically consistent — zd
is the exact derivative of z and zdd of zd — not finite differences.

Every kind is exactly zero before its ``start`` time [s]: the rig starts at its
loaded static equilibrium with the road at z_r = 0.

Edges (steps, bumps, the square wave, potholes) and amplitude ramps use the
quintic smoothstep ``S(s) = 10 s³ − 15 s⁴ + 6 s⁵`` over the stated rise time:
S, S' and S'' are continuous with S' = S'' = 0 at both ends, so z, ż and z̈ are
continuous (C²).  A raised cosine would be only C¹ (z̈ jumps at the edge ends).
Peak values of an edge of height h and rise time T: ż = 1.875 h/T,
|z̈| = 5.774 h/T².

Defaults are the seed's road profiles where the seed gives them (chapter in each
field's doc); where it is silent (timings, rise times, the square/chirp/pothole
values) the default is a documented choice.

Modules: :mod:`.base` (the :class:`Road` base, the registry
:func:`register_road`, :func:`make_road`), :mod:`.deterministic` (edges and
periodic kinds), :mod:`.tables` (CSV), :mod:`.iso8608` (random ISO 8608 roads).
A new kind is a ``@register_road("name")`` dataclass in one of them (or a new
module added to the import list below).

    >>> road = make_road("step", {"height": 0.06}, seed=None)
    >>> z, zd, zdd = road(np.linspace(0.0, 2.0, 201))
"""

from __future__ import annotations

# The kinds register themselves on import, in this order (the order of
# ``ROAD_KINDS``, of the scenario schema and of the messages listing kinds).
from . import deterministic, tables, iso8608  # noqa: F401
from .base import ROAD_KINDS, Road, RoadError, describe, make_road, register_road, road_param, smoothstep5
from .deterministic import BangBang, Bump, Chirp, Pothole, Sine, Square, Step, ThreeBumps
from .iso8608 import Iso8608, iso8608_classes
from .tables import CsvRoad

__all__ = [
    "ROAD_KINDS", "Road", "RoadError", "make_road", "describe", "register_road", "road_param", "iso8608_classes",
    "smoothstep5", "Bump", "Step", "ThreeBumps", "BangBang", "Pothole", "Sine", "Square", "Chirp", "CsvRoad",
    "Iso8608",
]
