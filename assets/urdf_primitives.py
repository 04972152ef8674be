"""Reading a URDF's numbers and primitive shapes for MuJoCo models written from it (used by
`assets/fr3/fr3_mjcf.py` and `benches/mujoco/sim_step_ratio.py`): one reading of the URDF's
origins and shapes for both."""


def floats(text, default="0 0 0"):
    """The numbers of a URDF attribute (`"0 0 0.1"`), or of `default` when it is absent."""
    return [float(v) for v in (text or default).split()]


def origin(element):
    """`(xyz, rpy)` of an element's `<origin>`, zero when it has none."""
    o = element.find("origin") if element is not None else None
    if o is None:
        return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    return floats(o.get("xyz")), floats(o.get("rpy"))


def mjcf_shape(geometry):
    """`(type, size)` of a URDF primitive (its `<geometry>`'s child) as an MJCF geom takes them
    (half lengths, a capsule's length being its cylinder's), or `None` for a mesh or an unknown
    shape."""
    if geometry.tag == "cylinder":
        return "cylinder", [float(geometry.get("radius")), float(geometry.get("length")) / 2]
    if geometry.tag == "capsule":
        return "capsule", [float(geometry.get("radius")), float(geometry.get("length")) / 2]
    if geometry.tag == "sphere":
        return "sphere", [float(geometry.get("radius"))]
    if geometry.tag == "box":
        return "box", [v / 2 for v in floats(geometry.get("size"))]
    return None
