"""Reading a URDF's numbers and primitive shapes for MuJoCo models written from it (used by
`assets/fr3/fr3_mjcf.py`, `benches/mujoco/sim_step_ratio.py` and the Python package's
examples): one reading of the URDF's origins and shapes for all."""

import xml.etree.ElementTree as ET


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


def chain_mjcf(path, base="base_link", friction="0.3 0.005 0.0001"):
    """The `<body>` lines of an MJCF `<worldbody>` for the URDF's tree from `base`: inertials,
    revolute joints as hinges with their limits, collision primitives as geoms (contype 1,
    conaffinity 0: they touch what the world adds with conaffinity 1, not each other) with
    `friction`, every body gravity compensated (`gravcomp="1"`). Returns the lines and the joint
    names in chain order. Used by `benches/mujoco/sim_step_ratio.py` and the Python package's
    MuJoCo examples."""
    robot = ET.parse(path).getroot()
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = {j.find("child").get("link"): j for j in robot.findall("joint")}
    children = {}
    for j in robot.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    names = []

    def geoms(link):
        out = []
        for c in link.findall("collision"):
            xyz, rpy = origin(c)
            shape = mjcf_shape(c.find("geometry")[0])
            if shape is None:
                continue
            kind, size = shape[0], " ".join(str(v) for v in shape[1])
            pose = f'pos="{xyz[0]} {xyz[1]} {xyz[2]}" euler="{rpy[0]} {rpy[1]} {rpy[2]}"'
            out.append(
                f'<geom type="{kind}" size="{size}" {pose} contype="1" conaffinity="0" '
                f'condim="3" friction="{friction}" mass="0"/>'
            )
        return out

    def inertial(link):
        i = link.find("inertial")
        if i is None:
            return ""
        xyz, _ = origin(i)
        m = float(i.find("mass").get("value"))
        t = i.find("inertia")
        full = " ".join(
            t.get(k) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        )
        return (
            f'<inertial pos="{xyz[0]} {xyz[1]} {xyz[2]}" mass="{m}" fullinertia="{full}"/>'
        )

    def body(name, joint, depth):
        link = links[name]
        xyz, rpy = origin(joint) if joint is not None else ([0, 0, 0], [0, 0, 0])
        pad = "  " * depth
        lines = [
            f'{pad}<body name="{name}" pos="{xyz[0]} {xyz[1]} {xyz[2]}" '
            f'euler="{rpy[0]} {rpy[1]} {rpy[2]}" gravcomp="1">'
        ]
        if joint is not None and joint.get("type") == "revolute":
            axis = floats(joint.find("axis").get("xyz"))
            limit = joint.find("limit")
            jname = joint.get("name")
            names.append(jname)
            lines.append(
                f'{pad}  <joint name="{jname}" type="hinge" axis="{axis[0]} {axis[1]} {axis[2]}" '
                f'range="{limit.get("lower")} {limit.get("upper")}" limited="true"/>'
            )
        inert = inertial(link)
        if inert:
            lines.append(pad + "  " + inert)
        lines += [pad + "  " + g for g in geoms(link)]
        for j in children.get(name, []):
            lines += body(j.find("child").get("link"), j, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    assert base not in joints, f"{path}: {base} is a child link"
    return body(base, None, 2), names
