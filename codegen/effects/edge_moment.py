"""Conservative bending moment on an edge: potential −m θ per unit edge length.

θ is the rotation, about the moment axis a, of the slope v = c_x r_x + c_y r_y that is
perpendicular to the edge in the reference: θ = atan2(v·b0, v·t0) with t0 the reference
direction of v and b0 = a × t0. Only the gradient and Hessian of θ enter Newton, and they
are single-valued rational functions, so the load is exact past 180° of rotation. The value
of θ is wrapped to (−π, π], so the energy this kernel returns is not the load's work past
half a turn; nothing in the runtime reports it as such.
"""

from .common import dot

NAME = "edge_moment"
MECH = ("rx", "ry")
ELEC = ()
PARAMS = ("m", "cx", "cy", "t0x", "t0y", "t0z", "b0x", "b0y", "b0z")
PARAM_DOC = {"m": "moment per unit edge length, N", "cx": "weight of r_x in v",
             "cy": "weight of r_y in v", "t0x": "reference direction t0 of v",
             "t0y": "", "t0z": "", "b0x": "a × t0", "b0y": "", "b0z": ""}


def density(g, p, ops):
    v = [p["cx"] * a + p["cy"] * b for a, b in zip(g["rx"], g["ry"], strict=True)]
    t0 = (p["t0x"], p["t0y"], p["t0z"])
    b0 = (p["b0x"], p["b0y"], p["b0z"])
    return -p["m"] * ops.atan2(dot(v, b0), dot(v, t0))
