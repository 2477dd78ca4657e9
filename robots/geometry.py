"""Link geometry read back from a URDF: the boxes used for collision and pictures."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots.rotations import rpy_to_matrix


@dataclass(frozen=True)
class LinkBox:
    """A box of a link, in the link frame.

    Attributes:
        link: link name.
        center: (3,) box centre [m].
        rotation: (3, 3) box axes in the link frame.
        size: (3,) full edge lengths [m].
        rgba: (4,) visual colour in [0, 1].
    """

    link: str
    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    rgba: tuple[float, ...]

    @property
    def quat_xyzw(self) -> np.ndarray:
        """Orientation as a unit quaternion (x, y, z, w)."""
        return matrix_to_quat_xyzw(self.rotation)


def matrix_to_quat_xyzw(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (3, 3) (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    quat = np.array(q)
    return quat / np.linalg.norm(quat)


def urdf_boxes(urdf_text: str) -> list[LinkBox]:
    """All ``<collision>`` boxes of a URDF, with the colour of the matching ``<visual>``."""
    root = ET.fromstring(urdf_text)
    out = []
    for link in root.findall("link"):
        colors = []
        for vis in link.findall("visual"):
            c = vis.find("material/color")
            colors.append(tuple(float(x) for x in str(c.get("rgba")).split()) if c is not None else (0.6, 0.6, 0.6, 1.0))
        for k, col in enumerate(link.findall("collision")):
            box = col.find("geometry/box")
            if box is None:
                continue
            o = col.find("origin")
            xyz = [float(x) for x in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
            rpy = [float(x) for x in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
            rot = rpy_to_matrix(torch.tensor(rpy, dtype=torch.float64)).numpy()
            size = np.array([float(x) for x in str(box.get("size")).split()])
            out.append(LinkBox(str(link.get("name")), np.array(xyz), rot, size, colors[k] if k < len(colors) else (0.6, 0.6, 0.6, 1.0)))
    return out
