"""Small SDF builders for task objects: rigid bodies with correct inertia, friction and colour."""

from __future__ import annotations

import numpy as np

COLORS = {  # name -> RGBA; the language side says these names
    "red": (0.85, 0.10, 0.10, 1.0),
    "green": (0.15, 0.65, 0.20, 1.0),
    "blue": (0.15, 0.30, 0.85, 1.0),
    "yellow": (0.95, 0.85, 0.15, 1.0),
    "orange": (0.95, 0.50, 0.10, 1.0),
    "purple": (0.55, 0.20, 0.70, 1.0),
    "white": (0.92, 0.92, 0.92, 1.0),
    "grey": (0.50, 0.50, 0.52, 1.0),
    "brown": (0.45, 0.30, 0.18, 1.0),
    "black": (0.10, 0.10, 0.10, 1.0),
}


def _rgba(color: str) -> str:
    return " ".join(str(c) for c in COLORS[color])


def _friction(mu: float) -> str:
    return (f"<drake:proximity_properties><drake:mu_dynamic>{mu}</drake:mu_dynamic>"
            f"<drake:mu_static>{mu}</drake:mu_static></drake:proximity_properties>")


def geometry_xml(shape: str, dims: tuple[float, ...]) -> str:
    if shape == "box":
        return f"<box><size>{dims[0]} {dims[1]} {dims[2]}</size></box>"
    if shape == "sphere":
        return f"<sphere><radius>{dims[0]}</radius></sphere>"
    if shape == "cylinder":
        return f"<cylinder><radius>{dims[0]}</radius><length>{dims[1]}</length></cylinder>"
    if shape == "capsule":
        return f"<capsule><radius>{dims[0]}</radius><length>{dims[1]}</length></capsule>"
    if shape == "ellipsoid":
        return f"<ellipsoid><radii>{dims[0]} {dims[1]} {dims[2]}</radii></ellipsoid>"
    raise ValueError(f"unknown shape {shape!r}")


def inertia_of(shape: str, dims: tuple[float, ...], mass: float) -> tuple[float, float, float]:
    if shape == "box":
        x, y, z = dims
        return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)
    if shape == "sphere":
        i = 0.4 * mass * dims[0] ** 2
        return (i, i, i)
    if shape in ("cylinder", "capsule"):
        r, length = dims[0], dims[1] + (4 * dims[0] / 3 if shape == "capsule" else 0.0)
        ixx = mass * (3 * r * r + length * length) / 12
        return (ixx, ixx, 0.5 * mass * r * r)
    if shape == "ellipsoid":
        a, b, c = dims
        return (mass * (b * b + c * c) / 5, mass * (a * a + c * c) / 5, mass * (a * a + b * b) / 5)
    raise ValueError(f"unknown shape {shape!r}")


def link_xml(name: str, parts: list[tuple[str, tuple[float, ...], tuple[float, ...], str]], mass: float,
             mu: float = 1.0, pose: tuple[float, ...] = (0, 0, 0, 0, 0, 0),
             inertia_box: tuple[float, float, float] | None = None, com: tuple[float, float, float] = (0, 0, 0),
             extra_collision_xml: str = "") -> str:
    """A link made of (shape, dims, xyz+rpy offset, colour) parts. Inertia is the first part's,
    or that of a solid box `inertia_box` about `com` for bodies made of many parts.
    `extra_collision_xml` adds collision-only elements (e.g. `contact_spheres_xml`)."""
    if inertia_box is not None:
        ixx, iyy, izz = inertia_of("box", inertia_box, mass)
    else:
        ixx, iyy, izz = inertia_of(parts[0][0], parts[0][1], mass)
    body = [f'<link name="{name}"><pose>{" ".join(map(str, pose))}</pose>',
            f"<inertial><pose>{com[0]} {com[1]} {com[2]} 0 0 0</pose><mass>{mass}</mass><inertia><ixx>{ixx}</ixx><iyy>{iyy}</iyy><izz>{izz}</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>"]
    for k, (shape, dims, offset, color) in enumerate(parts):
        offset_txt = " ".join(map(str, offset))
        geometry = geometry_xml(shape, dims)
        body.append(f'<collision name="{name}_c{k}"><pose>{offset_txt}</pose><geometry>{geometry}</geometry>'
                    f"{_friction(mu)}</collision>")
        body.append(f'<visual name="{name}_v{k}"><pose>{offset_txt}</pose><geometry>{geometry}</geometry>'
                    f"<material><diffuse>{_rgba(color)}</diffuse></material></visual>")
    body.append(extra_collision_xml)
    body.append("</link>")
    return "".join(body)


def model_sdf(model: str, links: list[str], joints: list[str] = (), static: bool = False) -> str:
    return ('<?xml version="1.0"?><sdf version="1.9" xmlns:drake="http://drake.mit.edu">'
            f'<model name="{model}"><static>{str(static).lower()}</static>{"".join(links)}{"".join(joints)}'
            "</model></sdf>")


def contact_spheres_xml(name: str, shape: str, dims: tuple[float, ...], offset: tuple[float, float, float] = (0, 0, 0),
                        radius_m: float = 0.004, proud_m: float = 0.0005, mu: float = 1.0) -> str:
    """Collision-only spheres at a box's 8 corners or around a cylinder's two rims, standing
    `proud_m` out of the faces. Point contact between two boxes (or a box and a flat cylinder end)
    is one point pair: a box resting on the table sinks 6-9 mm into it and rocks, and a stacked
    one slides. Spheres give flat faces several supporting points at the right height."""
    if shape == "box":
        h = [d / 2 - radius_m + proud_m for d in dims]
        centers = [(sx * h[0], sy * h[1], sz * h[2]) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    elif shape == "cylinder":
        r, hz = dims[0] - radius_m + proud_m, dims[1] / 2 - radius_m + proud_m
        centers = [(r * np.cos(a), r * np.sin(a), sz * hz) for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
                   for sz in (-1, 1)]
    else:
        raise ValueError(f"contact spheres are for boxes and cylinders, not {shape!r}")
    return "".join(
        f'<collision name="{name}_sphere{k}"><pose>{c[0] + offset[0]:.6f} {c[1] + offset[1]:.6f} '
        f'{c[2] + offset[2]:.6f} 0 0 0</pose><geometry><sphere><radius>{radius_m}</radius></sphere></geometry>'
        f"{_friction(mu)}</collision>" for k, c in enumerate(centers))


FOOT_PROUD_M = 0.003  # point contact lets resting bodies sink a few mm: the feet must take all of it


def resting_feet_xml(name: str, bottom_z: float, ring_m: float = 0.015, radius_m: float = 0.004,
                     proud_m: float = FOOT_PROUD_M, mu: float = 1.0) -> str:
    """Three collision-only spheres under a round object, `proud_m` below its lowest point: a real
    apple or lemon sits on a flattish base, while a rigid sphere on a plane rolls away at a touch."""
    centers = [(ring_m * np.cos(a), ring_m * np.sin(a), bottom_z + radius_m - proud_m)
               for a in np.linspace(0, 2 * np.pi, 3, endpoint=False)]
    return "".join(
        f'<collision name="{name}_foot{k}"><pose>{c[0]:.6f} {c[1]:.6f} {c[2]:.6f} 0 0 0</pose>'
        f"<geometry><sphere><radius>{radius_m}</radius></sphere></geometry>{_friction(mu)}</collision>"
        for k, c in enumerate(centers))


def rigid_object_sdf(name: str, shape: str, dims: tuple[float, ...], color: str, mass: float,
                     mu: float = 1.0, contact_spheres: bool = False) -> str:
    if shape in ("sphere", "ellipsoid"):
        extra = resting_feet_xml(name, -dims[-1], mu=mu)
    else:
        extra = contact_spheres_xml(name, shape, dims, mu=mu) if contact_spheres else ""
    return model_sdf(name, [link_xml(name, [(shape, dims, (0, 0, 0, 0, 0, 0), color)], mass, mu,
                                     extra_collision_xml=extra)])


def open_box_parts(inner: tuple[float, float], height: float, wall: float, color: str):
    """An open-top container (floor + 4 walls) as link parts, floor on z = 0 of the link."""
    ix, iy = inner
    ox, oy = ix + 2 * wall, iy + 2 * wall
    return [
        ("box", (ox, oy, wall), (0, 0, wall / 2, 0, 0, 0), color),
        ("box", (wall, oy, height), ((ix + wall) / 2, 0, height / 2, 0, 0, 0), color),
        ("box", (wall, oy, height), (-(ix + wall) / 2, 0, height / 2, 0, 0, 0), color),
        ("box", (ix, wall, height), (0, (iy + wall) / 2, height / 2, 0, 0, 0), color),
        ("box", (ix, wall, height), (0, -(iy + wall) / 2, height / 2, 0, 0, 0), color),
    ]


def pose_xyz_yaw(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    X = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    X[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    X[:3, 3] = (x, y, z)
    return X


def top_down_grasp(position: np.ndarray, yaw: float) -> np.ndarray:
    """A TCP pose pointing straight down (+Z_EE = -Z_base) with fingers closing along the yawed Y axis."""
    X = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    # EE axes in the base frame: x = (c, s, 0) flipped about it so that z points down.
    X[:3, 0] = (c, s, 0.0)
    X[:3, 1] = (s, -c, 0.0)
    X[:3, 2] = (0.0, 0.0, -1.0)
    X[:3, 3] = position
    return X
