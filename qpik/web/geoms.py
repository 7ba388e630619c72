"""MJCF geoms as triangle meshes: what the page draws of a model.

Each visible geom of a body that moves with the arm (or of the world body) becomes one
mesh in its body's frame — a box, sphere, capsule, cylinder or ellipsoid from MuJoCo's
``geom_size`` (half-sizes, m), its pose in the body (``geom_pos``, ``geom_quat``) and
its colour (the material's ``rgba`` when it has one, else ``geom_rgba``). Planes are
not meshes: the page draws the floor as a grid (:func:`floor_height`). Mocap bodies
(a scene's ``target`` marker) are left out: the gizmo shows the target.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import mujoco
import numpy as np
import trimesh.creation

_T = mujoco.mjtGeom
_SEGMENTS = 24  # facets around a round geom: smooth enough at teleop sizes, few bytes
_SUBDIVISIONS = 2  # icosphere refinement for spheres and ellipsoids


class GeomMesh(NamedTuple):
    """One geom, ready to draw.

    Attributes:
        name: Geom name, or ``geom<i>`` when it has none.
        body: Id of the body whose frame the mesh lives in.
        vertices: ``(V, 3)`` vertices in the geom's own frame (m).
        faces: ``(F, 3)`` vertex indices.
        position: Geom origin in the body frame (m).
        wxyz: Geom orientation in the body frame (unit quaternion, w first).
        rgb: Colour, 0–255 per channel.
        opacity: Alpha in [0, 1].
    """

    name: str
    body: int
    vertices: np.ndarray
    faces: np.ndarray
    position: np.ndarray
    wxyz: np.ndarray
    rgb: tuple[int, int, int]
    opacity: float


def _shape(kind: int, size: np.ndarray) -> trimesh.Trimesh | None:
    """The triangle mesh of a primitive from MuJoCo's half-sizes (m); None for the
    types drawn otherwise (plane) or not at all (mesh, heightfield, SDF)."""
    if kind == _T.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == _T.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=_SUBDIVISIONS, radius=size[0])
    if kind == _T.mjGEOM_CAPSULE:  # size = (radius, half-length of the cylinder part)
        return trimesh.creation.capsule(
            height=2.0 * size[1], radius=size[0], count=[_SEGMENTS, _SEGMENTS]
        )
    if kind == _T.mjGEOM_CYLINDER:  # size = (radius, half-height)
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_SEGMENTS)
    if kind == _T.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=_SUBDIVISIONS, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    return None


def geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo renders a geom with: its material's rgba, else its own."""
    material = int(model.geom_matid[geom])
    return model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom]


def geom_meshes(model: mujoco.MjModel) -> list[GeomMesh]:
    """Every drawable geom of ``model`` (see the module docstring), in model order."""
    out = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if model.body_mocapid[body] >= 0:
            continue
        rgba = geom_rgba(model, g)
        mesh = _shape(int(model.geom_type[g]), model.geom_size[g])
        if mesh is None or rgba[3] <= 0.0:
            continue
        rgb = cast("tuple[int, int, int]", tuple(round(255 * float(c)) for c in rgba[:3]))
        out.append(
            GeomMesh(
                model.geom(g).name or f"geom{g}",
                body,
                np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32),
                model.geom_pos[g].copy(),
                model.geom_quat[g].copy(),
                rgb,
                float(rgba[3]),
            )
        )
    return out


def floor_height(model: mujoco.MjModel) -> float | None:
    """Height (m) of the model's lowest horizontal plane geom of the world body, or
    None when it has none."""
    heights = []
    for g in range(model.ngeom):
        if model.geom_type[g] != _T.mjGEOM_PLANE or model.geom_bodyid[g] != 0:
            continue
        z_axis = np.zeros(9)
        mujoco.mju_quat2Mat(z_axis, model.geom_quat[g])
        if abs(z_axis[8]) > 1.0 - 1e-9:  # the plane's normal is the world's z
            heights.append(float(model.geom_pos[g][2]))
    return min(heights) if heights else None
