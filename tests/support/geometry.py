"""Small meshes the tests and scripts build scenes from."""

from __future__ import annotations

import numpy as np


def box_faces() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cube [−1, 1]³ with 4 vertices of its own per face (UV seams on every edge).

    corners (24, 3) and normals (24, 3) float64, uvs (24, 2) float64 in [0, 1] per face, faces (12, 3)
    int64, counter-clockwise seen from outside. Callers scale and place the corners.
    """
    corners, normals, uvs, faces = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(normal, u)
            base = len(corners)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corners.append(normal + du * u + dv * v)
                normals.append(normal)
                uvs.append(((du + 1) / 2, (dv + 1) / 2))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(corners), np.array(normals), np.array(uvs, np.float64), np.array(faces, np.int64)
