"""A tennis racket modelled with trimesh: geometry, mass properties, collision boxes.

Racket frame (all quantities of :class:`RacketModel` are expressed in it):

* origin at the grip point, ``spec.grip_offset`` from the butt along the handle;
* +x along the handle axis, from the butt towards the head tip;
* the face (string bed) lies in the x-y plane, +y across the face;
* +z is the face normal ``n`` (``face_normal == (0, 0, 1)``).

Hence the butt is at ``x = -grip_offset``, the tip at ``x = length - grip_offset``
and the sweet spot at ``(sweet_spot_from_butt - grip_offset, 0, 0)``.

Geometry (every part is a closed, watertight solid):

* handle: solid cylinder of ``handle_radius`` from the butt to ``x = handle_length``
  (from the butt);
* throat: two square beams (``frame_thickness`` cross-section) from the handle end
  to the head frame, symmetric about the x axis;
* head: elliptical ring frame (outer semi-axes ``head_length/2`` along x and
  ``head_width/2`` along y, radial width and z-thickness ``frame_thickness``)
  whose outer edge reaches the tip, plus a flat string-bed plate
  (:data:`STRING_BED_THICKNESS` thick) filling the ring's inner ellipse.

Mass properties are computed per part with trimesh and combined with the
parallel-axis theorem. The handle part carries ``spec.handle_mass`` (grip, butt cap
and shaft); the rest of the mass is spread at one uniform density over throat, head
frame and strings. Where the throat beams meet the handle and the ring their
volumes overlap by a few cm^3; the overlap is counted once per part (a small
modelling approximation).

Measured with the default :class:`RacketSpec` (0.300 kg, 0.685 m, handle 0.10 kg):
the balance point (COM) lies 0.342 m from the butt, as for a real racket (about
0.32-0.36 m); principal inertias about the COM are about [1.02e-3, 1.25e-2,
1.35e-2] kg m^2 (about x, y, z; the COM axes are principal by symmetry). With a
uniform density (handle_mass 0.050 kg) the racket would balance at 0.404 m,
head-heavy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
import trimesh

from swingopt.pipeline.errors import ConfigError

KEY_PREFIX = "robot.racket"
"""Config key prefix of :class:`RacketSpec` fields."""

STRING_BED_THICKNESS = 0.003
"""Thickness [m] of the string-bed plate (centred on z = 0)."""

HANDLE_SECTIONS = 128
"""Number of facets around the handle cylinder."""

ELLIPSE_SEGMENTS = 128
"""Number of segments around the head ellipse (a multiple of 4, so tip and sides are vertices)."""

THROAT_JUNCTION_RAD = 0.9
"""Angle [rad] of the throat/ring junction on the ring centre line, measured from
the head's -x apex (parametric ellipse angle)."""


@dataclass(frozen=True)
class RacketSpec:
    """All lengths in metres, mass in kg. Config key prefix: ``robot.racket``.

    Attributes:
        length: butt to head tip [m].
        mass: total mass [kg].
        head_length: head extent along the handle axis [m].
        head_width: head extent across the face [m].
        handle_length: handle length from the butt [m].
        handle_radius: handle cylinder radius [m].
        frame_thickness: head frame and throat beam cross-section size [m].
        grip_offset: butt to grip point (origin of the racket frame) [m].
        sweet_spot_from_butt: sweet spot distance from the butt along the axis [m].
        handle_mass: mass of the handle part (grip, butt cap, shaft) [kg]; the rest of
            ``mass`` is spread uniformly over throat, head frame and strings.
    """

    length: float = 0.685
    mass: float = 0.300
    head_length: float = 0.32
    head_width: float = 0.25
    handle_length: float = 0.20
    handle_radius: float = 0.0145
    frame_thickness: float = 0.02
    grip_offset: float = 0.09
    sweet_spot_from_butt: float = 0.50
    handle_mass: float = 0.10

    def validate(self) -> None:
        """Check the spec is physically consistent.

        Raises:
            ConfigError: naming the offending ``robot.racket.<field>`` key, its
                value and the allowed range.
        """
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v) or v <= 0:
                raise ConfigError(f"{KEY_PREFIX}.{f.name}", v, "> 0 (finite number)")
        if self.handle_length + self.head_length >= self.length:
            raise ConfigError(
                f"{KEY_PREFIX}.length",
                self.length,
                f"> handle_length + head_length = {self.handle_length + self.head_length}",
                "the throat needs a positive length",
            )
        if self.grip_offset >= self.handle_length:
            raise ConfigError(f"{KEY_PREFIX}.grip_offset", self.grip_offset, f"< handle_length = {self.handle_length}")
        half_min = min(self.head_length, self.head_width) / 2.0
        if self.frame_thickness >= half_min:
            raise ConfigError(
                f"{KEY_PREFIX}.frame_thickness", self.frame_thickness, f"< min(head_length, head_width)/2 = {half_min}"
            )
        if self.frame_thickness <= STRING_BED_THICKNESS:
            raise ConfigError(
                f"{KEY_PREFIX}.frame_thickness", self.frame_thickness, f"> string bed thickness {STRING_BED_THICKNESS}"
            )
        if self.handle_mass >= self.mass:
            raise ConfigError(f"{KEY_PREFIX}.handle_mass", self.handle_mass, f"< mass = {self.mass}")
        lo, hi = self.length - self.head_length, self.length
        if not lo < self.sweet_spot_from_butt < hi:
            raise ConfigError(
                f"{KEY_PREFIX}.sweet_spot_from_butt", self.sweet_spot_from_butt, f"inside the head: ({lo}, {hi})"
            )


@dataclass(frozen=True)
class RacketBox:
    """Axis-aligned collision box in the racket frame.

    Attributes:
        name: part name (``handle``, ``throat`` or ``head``).
        center: (3,) box centre [m].
        size: (3,) full edge lengths along x, y, z [m].
    """

    name: str
    center: np.ndarray
    size: np.ndarray


@dataclass(frozen=True)
class RacketModel:
    """A built racket; everything in the racket frame (see module docstring).

    Attributes:
        spec: the spec it was built from.
        mesh: watertight visual mesh (concatenation of the watertight parts).
        mass: total mass [kg], equal to ``spec.mass``.
        com: (3,) centre of mass [m].
        inertia: (3, 3) inertia tensor about the COM, racket-frame axes [kg m^2].
        collision_boxes: handle, throat and head boxes.
        sweet_spot: (3,) sweet spot [m].
        face_normal: (3,) unit face normal, ``(0, 0, 1)``.
        parts: part name -> watertight part mesh (handle, throat, frame, strings).
        density: density of throat, head frame and strings [kg/m^3] (the handle's follows from ``spec.handle_mass``).
    """

    spec: RacketSpec
    mesh: trimesh.Trimesh
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    collision_boxes: list[RacketBox]
    sweet_spot: np.ndarray
    face_normal: np.ndarray
    parts: dict[str, trimesh.Trimesh] = field(default_factory=dict)
    density: float = 0.0

    @property
    def balance_from_butt(self) -> float:
        """Balance point: COM distance from the butt along the handle axis [m]."""
        return float(self.com[0] + self.spec.grip_offset)


def _ellipse(a: float, b: float, cx: float, n: int = ELLIPSE_SEGMENTS) -> np.ndarray:
    """(n, 2) counter-clockwise points of an ellipse centred at (cx, 0)."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([cx + a * np.cos(t), b * np.sin(t)])


def _prism(verts2d: np.ndarray, faces: np.ndarray, thickness: float) -> trimesh.Trimesh:
    """Extrude a 2D triangulation in z, centred on z = 0."""
    mesh = trimesh.creation.extrude_triangulation(verts2d, faces, thickness)
    mesh.apply_translation([0.0, 0.0, -thickness / 2.0])
    return mesh


def _ring(a: float, b: float, width: float, cx: float, thickness: float) -> trimesh.Trimesh:
    """Elliptical ring: outer semi-axes (a, b), inner (a - width, b - width)."""
    n = ELLIPSE_SEGMENTS
    outer, inner = _ellipse(a, b, cx), _ellipse(a - width, b - width, cx)
    k = np.arange(n)
    k1 = (k + 1) % n
    faces = np.vstack([np.column_stack([k, k1, n + k1]), np.column_stack([k, n + k1, n + k])])
    return _prism(np.vstack([outer, inner]), faces, thickness)


def _plate(a: float, b: float, cx: float, thickness: float) -> trimesh.Trimesh:
    """Elliptical plate (fan triangulation) of semi-axes (a, b)."""
    n = ELLIPSE_SEGMENTS
    rim = _ellipse(a, b, cx)
    k = np.arange(n)
    faces = np.column_stack([np.full(n, n), k, (k + 1) % n])
    return _prism(np.vstack([rim, [[cx, 0.0]]]), faces, thickness)


def _beam(p0: np.ndarray, p1: np.ndarray, size: float) -> trimesh.Trimesh:
    """Square beam (size x size cross-section) from p0 to p1 in the x-y plane."""
    d = p1 - p0
    length = float(np.linalg.norm(d))
    tf = trimesh.transformations.rotation_matrix(np.arctan2(d[1], d[0]), [0.0, 0.0, 1.0])
    tf[:2, 3] = (p0 + p1) / 2.0
    return trimesh.creation.box(extents=[length, size, size], transform=tf)


def _throat_line(spec: RacketSpec) -> tuple[np.ndarray, np.ndarray]:
    """Centre line of the +y throat beam: handle end -> ring centre line, (2,) points [m]."""
    g, t = spec.grip_offset, spec.frame_thickness
    a, b = spec.head_length / 2.0, spec.head_width / 2.0
    cx = spec.length - a - g
    start = np.array([spec.handle_length - g, max(spec.handle_radius - t / 2.0, t / 2.0)])
    phi = np.pi - THROAT_JUNCTION_RAD
    junction = np.array([cx + (a - t / 2.0) * np.cos(phi), (b - t / 2.0) * np.sin(phi)])
    return start, junction


def build_parts(spec: RacketSpec) -> dict[str, trimesh.Trimesh]:
    """Build the watertight part meshes in the racket frame.

    Args:
        spec: validated racket spec.

    Returns:
        ``{"handle", "throat", "frame", "strings"}`` -> mesh (metres).
    """
    g, t = spec.grip_offset, spec.frame_thickness
    x_butt, x_handle_end = -g, spec.handle_length - g
    a, b = spec.head_length / 2.0, spec.head_width / 2.0
    cx = spec.length - a - g  # head centre
    handle = trimesh.creation.cylinder(
        radius=spec.handle_radius, segment=[[x_butt, 0.0, 0.0], [x_handle_end, 0.0, 0.0]], sections=HANDLE_SECTIONS
    )
    start, junction = _throat_line(spec)
    beams = [_beam(start * [1.0, s], junction * [1.0, s], t) for s in (1.0, -1.0)]
    throat = trimesh.util.concatenate(beams)
    frame = _ring(a, b, t, cx, t)
    strings = _plate(a - t, b - t, cx, STRING_BED_THICKNESS)
    return {"handle": handle, "throat": throat, "frame": frame, "strings": strings}


def _collision_boxes(spec: RacketSpec, parts: dict[str, trimesh.Trimesh]) -> list[RacketBox]:
    g, t = spec.grip_offset, spec.frame_thickness
    handle = RacketBox(
        "handle",
        np.array([spec.handle_length / 2.0 - g, 0.0, 0.0]),
        np.array([spec.handle_length, 2 * spec.handle_radius, 2 * spec.handle_radius]),
    )
    x0, x1 = spec.handle_length - g, spec.length - spec.head_length - g
    # beam centre line at the head start, plus the beam's half-width measured along y
    (bx0, by0), (bx1, by1) = _throat_line(spec)
    slope = (by1 - by0) / (bx1 - bx0)
    y_half = by0 + slope * (x1 - bx0) + t / 2.0 * np.hypot(1.0, slope)
    throat = RacketBox("throat", np.array([(x0 + x1) / 2.0, 0.0, 0.0]), np.array([x1 - x0, 2 * y_half, t]))
    head = RacketBox(
        "head",
        np.array([spec.length - spec.head_length / 2.0 - g, 0.0, 0.0]),
        np.array([spec.head_length, spec.head_width, t]),
    )
    return [handle, throat, head]


def build_racket(spec: RacketSpec) -> RacketModel:
    """Build the racket mesh and its mass properties.

    Args:
        spec: racket dimensions; validated first.

    Returns:
        The :class:`RacketModel`, in the racket frame.

    Raises:
        ConfigError: if ``spec`` is invalid (see :meth:`RacketSpec.validate`).
    """
    spec.validate()
    parts = build_parts(spec)
    vols = {k: float(m.volume) for k, m in parts.items()}
    rest = sum(v for k, v in vols.items() if k != "handle")
    density = (spec.mass - spec.handle_mass) / rest
    densities = {k: (spec.handle_mass / vols["handle"] if k == "handle" else density) for k in parts}
    masses = {k: densities[k] * v for k, v in vols.items()}
    coms = {k: np.asarray(m.center_mass, dtype=float) for k, m in parts.items()}
    com = np.sum([masses[k] * coms[k] for k in parts], axis=0) / spec.mass
    inertia = np.zeros((3, 3))
    for k, m in parts.items():
        d = coms[k] - com
        # trimesh's moment_inertia is about the part COM at unit density
        inertia += densities[k] * np.asarray(m.moment_inertia) + masses[k] * (d @ d * np.eye(3) - np.outer(d, d))
    inertia = (inertia + inertia.T) / 2.0
    mesh = trimesh.util.concatenate(list(parts.values()))
    assert isinstance(mesh, trimesh.Trimesh)
    return RacketModel(
        spec=spec,
        mesh=mesh,
        mass=float(sum(masses.values())),
        com=com,
        inertia=inertia,
        collision_boxes=_collision_boxes(spec, parts),
        sweet_spot=np.array([spec.sweet_spot_from_butt - spec.grip_offset, 0.0, 0.0]),
        face_normal=np.array([0.0, 0.0, 1.0]),
        parts=parts,
        density=density,
    )


def export_obj(model: RacketModel) -> str:
    """OBJ text of the racket's visual mesh (metres, racket frame).

    Args:
        model: a built racket.

    Returns:
        Wavefront OBJ text (vertices and faces, no normals or materials).
    """
    text = trimesh.exchange.obj.export_obj(model.mesh, include_normals=False, include_color=False, include_texture=False)
    return f"# swingopt racket, length {model.spec.length} m, racket frame (origin at grip, +x to tip, +z face normal)\n" + text
