"""A MuJoCo model's own bodies as visualization_msgs markers: each visible geom (its
spheres, capsules, cylinders, boxes, ellipsoids, planes and meshes) at its pose in 3-D,
so that a viewer (Foxglove's 3-D panel, RViz) draws any arm as its model has it.

Geoms that move are drawn at every step of a throw; those fixed to the world (a table,
the floor) at its first step only, where they stay until the next throw's DELETEALL.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHAPES_NS = 'model'
# MuJoCo's visible geom groups by default (its viewer shows 0, 1 and 2)
VISIBLE_GROUPS = 3
# a plane of size 0 is infinite: drawn this wide
PLANE_SIZE = 5.0


@dataclass(frozen=True)
class Shapes:
    """The drawn geoms of a model and their poses at each step of a throw."""

    kinds: tuple  # Marker types
    scales: np.ndarray  # (G, 3)
    colours: np.ndarray  # (G, 4)
    moving: np.ndarray  # (G,) bool
    meshes: dict  # geom index -> (n, 3) triangle corners in the geom's frame
    positions: np.ndarray  # (steps, G, 3)
    quaternions: np.ndarray  # (steps, G, 4), w first


def drawn_geoms(mujoco, m, skip_bodies=()) -> list[int]:
    """The geoms a viewer shows: visible groups, not transparent, not of `skip_bodies`."""
    return [g for g in range(m.ngeom) if m.geom_group[g] < VISIBLE_GROUPS
            and m.geom_rgba[g][3] > 0 and int(m.geom_bodyid[g]) not in skip_bodies]


def _kind_and_scale(mujoco, m, g):
    from visualization_msgs.msg import Marker

    t, size = int(m.geom_type[g]), m.geom_size[g]
    geom = mujoco.mjtGeom
    if t == geom.mjGEOM_SPHERE:
        return Marker.SPHERE, (2 * size[0],) * 3
    if t == geom.mjGEOM_ELLIPSOID:
        return Marker.SPHERE, tuple(2 * size)
    if t in (geom.mjGEOM_CAPSULE, geom.mjGEOM_CYLINDER):
        ends = 2 * size[0] if t == geom.mjGEOM_CAPSULE else 0.0
        return Marker.CYLINDER, (2 * size[0], 2 * size[0], 2 * size[1] + ends)
    if t == geom.mjGEOM_BOX:
        return Marker.CUBE, tuple(2 * size)
    if t == geom.mjGEOM_PLANE:
        return Marker.CUBE, (2 * size[0] or 2 * PLANE_SIZE, 2 * size[1] or 2 * PLANE_SIZE, 1e-3)
    if t == geom.mjGEOM_MESH:
        return Marker.TRIANGLE_LIST, (1.0, 1.0, 1.0)
    return None, None  # a height field or an SDF: not drawn


def _mesh_triangles(m, g) -> np.ndarray:
    mesh = int(m.geom_dataid[g])
    vert = m.mesh_vert[m.mesh_vertadr[mesh]:m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    faces = m.mesh_face[m.mesh_faceadr[mesh]:m.mesh_faceadr[mesh] + m.mesh_facenum[mesh]]
    return vert[faces.reshape(-1)]


def shapes_of(mujoco, m, qposes: np.ndarray, skip_bodies=()) -> Shapes:
    """The drawn geoms of model m at each of `qposes` (steps, nq)."""
    geoms, kinds, scales = [], [], []
    for g in drawn_geoms(mujoco, m, skip_bodies):
        kind, scale = _kind_and_scale(mujoco, m, g)
        if kind is not None:
            geoms.append(g)
            kinds.append(kind)
            scales.append(scale)
    d = mujoco.MjData(m)
    positions = np.empty((len(qposes), len(geoms), 3))
    quaternions = np.empty((len(qposes), len(geoms), 4))
    for k, q in enumerate(qposes):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        positions[k] = d.geom_xpos[geoms]
        for i, g in enumerate(geoms):
            mujoco.mju_mat2Quat(quaternions[k, i], d.geom_xmat[g])
    meshes = {i: _mesh_triangles(m, g) for i, g in enumerate(geoms)
              if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH)}
    return Shapes(tuple(kinds), np.array(scales, dtype=float).reshape(-1, 3),
                  m.geom_rgba[geoms].astype(float).reshape(-1, 4),
                  np.array([m.body_weldid[m.geom_bodyid[g]] != 0 for g in geoms], dtype=bool),
                  meshes, positions, quaternions)


def shape_markers(shapes: Shapes, step: int, header_stamp, frame: str) -> list:
    """The markers of one step (0-based) of a throw: every geom at the first step, the
    moving ones after it."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker

    out = []
    for i, kind in enumerate(shapes.kinds):
        if step and not shapes.moving[i]:
            continue
        marker = Marker(type=kind, id=i, ns=SHAPES_NS, action=Marker.ADD)
        marker.header.stamp = header_stamp
        marker.header.frame_id = frame
        p, q = shapes.positions[step, i], shapes.quaternions[step, i]
        marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = map(float, p)
        marker.pose.orientation.w, marker.pose.orientation.x, marker.pose.orientation.y, \
            marker.pose.orientation.z = map(float, q)
        marker.scale.x, marker.scale.y, marker.scale.z = map(float, shapes.scales[i])
        marker.color = ColorRGBA(**dict(zip('rgba', map(float, shapes.colours[i]))))
        if i in shapes.meshes:
            marker.points = [Point(x=float(a), y=float(b), z=float(c))
                             for a, b, c in shapes.meshes[i]]
        out.append(marker)
    return out
