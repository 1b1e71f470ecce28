"""The C-grid of the section: wall functions and their calibrated y+ law, the first-cell height,
mesh levels and the blockMeshDict text.

Six blockMesh blocks (upper/lower x front/rear/wake) with spline edges through the section, far
field at ``farfield_chords`` chords; the first-cell height h1 follows from a target mean wall y+
with the flat-plate skin friction c_f = 0.026 Re_c^(-1/7) (Schlichting) calibrated on measured
runs per wall function (:data:`WALL_FUNCTIONS`): y+_mean = a (y+_fp)^b,
y+_fp = (h1 / 2) U sqrt(c_f / 2) / nu (:func:`yplus_estimate`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gkflight.identification.section_geometry import CoordinateSection, Naca4

__all__ = ["SPAN_CHORDS", "WALL_FUNCTION_YPLUS_RANGE", "skin_friction", "WallFunction", "WALL_FUNCTIONS",
           "DEFAULT_WALL_FUNCTION", "YPLUS_COEFFICIENT", "YPLUS_EXPONENT", "wall_function", "flat_plate_yplus",
           "first_cell_height", "yplus_estimate", "MeshSpec", "FLAT_PLATE_WALL_CELL", "MESH_LEVELS", "mesh_spec",
           "geometric_ratio", "mesh_first_cell_height", "RESOLVED_WALL_MAX_GROWTH", "RESOLVED_WAKE_ASPECT_RATIO",
           "resolved_wall_mesh", "RESOLVED_MESH_LEVELS", "DEFAULT_RESOLVED_MESH", "with_farfield",
           "block_mesh_dict"]

WALL_FUNCTION_YPLUS_RANGE = (30.0, 300.0)
SPAN_CHORDS = 0.1  # thickness of the one-cell-deep 2-D mesh, in chords
#: Wall-layer growth ratio of a wall-resolved mesh (the boundary layer and its transition in the layer).
RESOLVED_WALL_MAX_GROWTH = 1.12
#: Aspect ratio of the wake-line cells at the outflow of a wall-resolved mesh (checkMesh fails
#: above 1000): their normal size there is the last wake cell / this, not the wall cell.
RESOLVED_WAKE_ASPECT_RATIO = 200.0


def skin_friction(reynolds_x):
    """Turbulent flat-plate c_f = 0.026 Re_x^(-1/7) (Schlichting)."""
    return 0.026 * np.asarray(reynolds_x, dtype=float) ** (-1.0 / 7.0)


@dataclass(frozen=True)
class WallFunction:
    """A wall treatment of the aerofoil patch (``nut`` patch type; k: ``kqRWallFunction``, omega:
    ``omegaWallFunction``) and its calibrated mean wall y+,

        y+_mean = coefficient (y+_fp)^exponent,  y+_fp the flat-plate estimate at x = c
        (:func:`flat_plate_yplus`),

    measured = OpenFOAM ``yPlus``, face average over the aerofoil (pitching runs: averaged over
    the writes after the first cycle).  The ``yPlus`` function object reports the wall function's
    own y+: from the wall shear (u_tau) for Spalding's law, from k (C_mu^0.25 sqrt(k) y / nu)
    for ``nutkWallFunction``; so the two laws differ by more than the wall cell."""

    name: str
    nut: str  # OpenFOAM patch type of nut on the aerofoil
    coefficient: float
    exponent: float
    note: str = ""
    #: a resolved wall (no wall function: k = 0 on the wall, the viscous sublayer in the mesh)
    resolved: bool = False
    #: the mean wall y+ the treatment is valid for
    yplus_range: tuple = WALL_FUNCTION_YPLUS_RANGE

    def law(self) -> dict:
        return {"wall_function": self.name, "nut": self.nut, "coefficient": self.coefficient,
                "exponent": self.exponent}


#: Wall treatments.  "spalding" (the default): Spalding's single law of the wall, valid from the
#: viscous sublayer to the log layer (y+-insensitive).  Calibration (NACA 0012, Re 3e5, coarse
#: mesh, steady 0, 4 and 20 deg at h1 = 0.0050 c and 0.0112 c; docs/cfd.md "Wall y+"):
#: exponent the geometric mean of the three measured y+ ratios, coefficient the mean of the six.
#: "log": ``nutkWallFunction``, the treatment of the meshes before (log law from k, laminar below
#: y+ = 11); calibrated on the 15 cases of the first shipped study at h1 = 0.0050 c and the
#: paired steady runs at 0.0091 c: 1.592 (y+_fp)^0.74.
#: "low_re": no wall function, for a wall-resolved mesh (first cell at y+ <= 1: the viscous
#: sublayer, where the transition model needs it); sized by the plain flat-plate estimate
#: (coefficient 1, exponent 1), whose u_tau is the turbulent one: an upper bound for a laminar wall.
WALL_FUNCTIONS = {
    "spalding": WallFunction("spalding", "nutUSpaldingWallFunction", 1.477, 0.85,
                             "Spalding's law of the wall, viscous sublayer to log layer (y+-insensitive)"),
    "log": WallFunction("log", "nutkWallFunction", 1.592, 0.74,
                        "log law from k (nutkWallFunction), laminar below y+ = 11"),
    "low_re": WallFunction("low_re", "nutLowReWallFunction", 1.0, 1.0,
                           "no wall function: the viscous sublayer resolved (y+ <= 1)", resolved=True,
                           yplus_range=(0.0, 1.0)),
}
DEFAULT_WALL_FUNCTION = "spalding"
#: The default wall function's law (the coefficient and exponent of :func:`yplus_estimate`).
YPLUS_COEFFICIENT = WALL_FUNCTIONS[DEFAULT_WALL_FUNCTION].coefficient
YPLUS_EXPONENT = WALL_FUNCTIONS[DEFAULT_WALL_FUNCTION].exponent


def wall_function(name: str) -> WallFunction:
    if name not in WALL_FUNCTIONS:
        raise ValueError(f"unknown wall function {name!r}: choose one of {', '.join(WALL_FUNCTIONS)}")
    return WALL_FUNCTIONS[name]


def flat_plate_yplus(reynolds: float, height: float, chord: float = 1.0, x_over_c=1.0):
    """y+ of a first cell centre at x / c on a turbulent flat plate: (h1 / 2) U sqrt(c_f / 2) / nu."""
    rx = reynolds * np.asarray(x_over_c, dtype=float)
    return 0.5 * height / chord * reynolds * np.sqrt(skin_friction(rx) / 2)


def first_cell_height(reynolds: float, yplus: float, chord: float = 1.0, coefficient: float = YPLUS_COEFFICIENT,
                      exponent: float = YPLUS_EXPONENT) -> float:
    """Wall-cell height h1 (m) whose estimated mean wall y+ is ``yplus``: the flat-plate height
    (x = c) for y+_fp = (yplus / coefficient)^(1 / exponent) (1, 1: the plain flat-plate sizing)."""
    friction_velocity_ratio = math.sqrt(float(skin_friction(reynolds)) / 2)  # u_tau / U
    flat_plate = (yplus / coefficient) ** (1.0 / exponent)
    return 2.0 * flat_plate * chord / (reynolds * friction_velocity_ratio)


def yplus_estimate(reynolds: float, height: float, chord: float = 1.0, x_over_c=1.0,
                   coefficient: float = YPLUS_COEFFICIENT, exponent: float = YPLUS_EXPONENT):
    """Estimated mean wall y+ of first cells of height h1: coefficient (y+_fp)^exponent."""
    return coefficient * flat_plate_yplus(reynolds, height, chord, x_over_c) ** exponent


@dataclass(frozen=True)
class MeshSpec:
    """C-grid resolution: cells per side along the front (LE..split) and rear (split..TE) of
    the section, along the wake, and normal to the wall; target mean wall y+ of the first
    cell, sized with y+_mean = ``yplus_calibration`` (y+_fp)^``yplus_exponent`` (None: the law of
    the run's wall function, :data:`WALL_FUNCTIONS`; 1, 1: the plain flat-plate sizing of the
    meshes before the calibration, :data:`FLAT_PLATE_WALL_CELL`)."""

    name: str
    surface_front: int
    surface_rear: int
    wake: int
    normal: int
    wall_yplus: float = 36.0
    farfield_chords: float = 16.0
    split_x_c: float = 0.3
    leading_edge_ratio: float = 0.15  # LE cell / mean front cell
    trailing_edge_ratio: float = 0.3  # TE cell / mean rear cell
    first_cell_height_c: float | None = None  # overrides wall_yplus when given
    wall_layer_c: float | None = None  # wall layer (chords) with a mild normal growth (None: max(0.2, 1.5 n h1)) ...
    wall_layer_fraction: float = 0.5  # ... holding this fraction of the normal cells
    yplus_calibration: float | None = None  # sizing law; None: the run's wall function's
    yplus_exponent: float | None = None
    #: wall-resolved meshes: first normal cell (chords) at the wake outflow, one geometric grading
    #: from there to the far field (None: the wall grading with RESOLVED_WAKE_ASPECT_RATIO)
    wake_outflow_cell_c: float | None = None
    #: accept checkMesh's only failure "High aspect ratio cells" (aspect ratio > 1000): with the far
    #: field beyond about 30 c the far-field cells above the rear of the section (0.7 c of far-field
    #: edge over ``surface_rear`` cells, several chords high) exceed it, far from the section
    accept_high_aspect_ratio: bool = False

    def __post_init__(self):
        for key in ("surface_front", "surface_rear", "wake", "normal"):
            if int(getattr(self, key)) < 4:
                raise ValueError(f"MeshSpec.{key} must be >= 4 cells, got {getattr(self, key)!r}")
        if not 4.0 <= self.farfield_chords <= 100.0:
            raise ValueError(f"MeshSpec.farfield_chords must be in 4..100, got {self.farfield_chords!r}")
        if not 0.1 <= self.split_x_c <= 0.6:
            raise ValueError(f"MeshSpec.split_x_c must be in 0.1..0.6, got {self.split_x_c!r}")

    @property
    def cells(self) -> int:
        return 2 * (self.surface_front + self.surface_rear + self.wake) * self.normal

    def refined(self, factor: float, name: str) -> "MeshSpec":
        """Same first-cell height, ``factor`` times the cells along the surface, wake and normal."""
        return replace(self, name=name, surface_front=round(self.surface_front * factor),
                       surface_rear=round(self.surface_rear * factor), wake=round(self.wake * factor),
                       normal=round(self.normal * factor))


#: The wall cell of the meshes before the y+ calibration (the first shipped NACA 0012 study and
#: its mesh-convergence runs, with nutkWallFunction): flat-plate y+ 35 at x = c, h1 = 0.0050 c at
#: Re 3e5, measured mean y+ 19..25.  ``replace(MESH_LEVELS["coarse"], **FLAT_PLATE_WALL_CELL)`` with
#: ``CfdRun(wall_function="log", check_wall_yplus=False)`` re-runs those cases.
FLAT_PLATE_WALL_CELL = {"wall_yplus": 35.0, "yplus_calibration": 1.0, "yplus_exponent": 1.0, "wall_layer_c": 0.2}

MESH_LEVELS = {
    "smoke": MeshSpec("smoke", 12, 12, 10, 18, farfield_chords=10.0, leading_edge_ratio=0.3),
    "coarse": MeshSpec("coarse", 32, 32, 24, 40),
    "medium": MeshSpec("medium", 45, 45, 34, 56),
    "fine": MeshSpec("fine", 64, 64, 48, 80),
}


#: Wall-resolved levels (first cell 1e-4 c: mean wall y+ 0.5-0.65, max 2.1-2.8 at the suction
#: peak on NACA 0012 at Re 3e5; wall layer 0.05 c of 32 cells, growth 1.14; LE cell 0.00225 c; wake
#: outflow first normal cell 0.01 c).  "resolved" is the best-behaved mesh of the transition trials
#: (cases/cfd/transition_trials, t06b, 24,576 cells); "resolved_coarse" and "resolved_fine" scale its
#: cells along the surface, the wake and normal to the wall by 1/sqrt(2) and sqrt(2) (same wall cell).
RESOLVED_MESH_LEVELS = {
    "resolved": MeshSpec("resolved", 48, 112, 32, 64, wall_yplus=1.0, leading_edge_ratio=0.36,
                         first_cell_height_c=1e-4, wall_layer_c=0.05, wake_outflow_cell_c=0.01),
}
DEFAULT_RESOLVED_MESH = "resolved"


def _scaled_resolved(factor: float, name: str) -> MeshSpec:
    base = RESOLVED_MESH_LEVELS[DEFAULT_RESOLVED_MESH]
    front = round(base.surface_front * factor)
    # the LE cell stays 0.00225 c: the ratio follows the front count (LE cell = ratio split / front)
    return replace(base.refined(factor, name), leading_edge_ratio=base.leading_edge_ratio * front / base.surface_front)


RESOLVED_MESH_LEVELS["resolved_coarse"] = _scaled_resolved(1 / math.sqrt(2), "resolved_coarse")
RESOLVED_MESH_LEVELS["resolved_fine"] = _scaled_resolved(math.sqrt(2), "resolved_fine")


def mesh_spec(level) -> MeshSpec:
    if isinstance(level, MeshSpec):
        return level
    levels = {**MESH_LEVELS, **RESOLVED_MESH_LEVELS}
    if level not in levels:
        raise ValueError(f"unknown mesh level {level!r}: choose one of {', '.join(levels)}")
    return levels[level]


def with_farfield(level, farfield_chords: float, growth: float = 1.2) -> MeshSpec:
    """``level`` with its far field at ``farfield_chords`` chords: the wake and the outer normal
    region gain log(R' / R) / log(growth) cells each (the same wall layer, about the same outer
    growth), and a wake outflow cell scales with R; named ``<level>_ff<R'>``."""
    base = mesh_spec(level)
    if math.isclose(farfield_chords, base.farfield_chords):
        return base
    extra = round(math.log(farfield_chords / base.farfield_chords) / math.log(growth))
    layer_cells = max(2, round(base.wall_layer_fraction * base.normal))
    normal = max(base.normal + extra, layer_cells + 4)
    outflow = (None if base.wake_outflow_cell_c is None
               else base.wake_outflow_cell_c * farfield_chords / base.farfield_chords)
    return replace(base, name=f"{base.name}_ff{farfield_chords:g}", farfield_chords=float(farfield_chords),
                   wake=max(base.wake + extra, 4), normal=normal, wall_layer_fraction=layer_cells / normal,
                   wake_outflow_cell_c=outflow, accept_high_aspect_ratio=farfield_chords > base.farfield_chords)


def geometric_ratio(length: float, cells: int, first: float) -> float:
    """Growth ratio r with first * (r^n - 1) / (r - 1) = length (bisection on log r)."""
    if first * cells >= length:
        return 1.0
    lo, hi = 1.0 + 1e-12, 2.0
    while first * (hi ** cells - 1) / (hi - 1) < length:
        hi *= 1.5
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if first * (mid ** cells - 1) / (mid - 1) < length:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _expansion_for_ends(length: float, cells: int, first: float) -> float:
    """blockMesh expansion (last / first cell) of ``cells`` cells over ``length`` starting at ``first``."""
    return geometric_ratio(length, cells, first) ** (cells - 1)


def _mean_to_end_expansion(cells: int, end_ratio: float) -> float:
    """Expansion (last/first) whose first cell is ``end_ratio`` times the mean cell size."""
    target = end_ratio  # first / mean = n (r - 1) / (r^n - 1) for ratio r
    lo, hi = 1.0 + 1e-12, 3.0
    def first_over_mean(r):
        return cells * (r - 1) / (r ** cells - 1)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if first_over_mean(mid) > target:
            lo = mid
        else:
            hi = mid
    return (0.5 * (lo + hi)) ** (cells - 1)


def mesh_first_cell_height(mesh: MeshSpec, chord: float, reynolds: float,
                           wall: str | WallFunction = DEFAULT_WALL_FUNCTION) -> float:
    """h1 (m): ``mesh.first_cell_height_c`` if given, else sized for ``mesh.wall_yplus`` with the
    mesh's sizing law or, when that is None, the law of the wall function ``wall``."""
    if mesh.first_cell_height_c is not None:
        return mesh.first_cell_height_c * chord
    law = wall if isinstance(wall, WallFunction) else wall_function(wall)
    coefficient = law.coefficient if mesh.yplus_calibration is None else mesh.yplus_calibration
    exponent = law.exponent if mesh.yplus_exponent is None else mesh.yplus_exponent
    return first_cell_height(reynolds, mesh.wall_yplus, chord, coefficient, exponent)


def resolved_wall_mesh(level, reynolds: float, chord: float, yplus: float = 1.0,
                       max_growth: float = RESOLVED_WALL_MAX_GROWTH) -> MeshSpec:
    """``level`` with its first cell sized for a mean wall y+ of ``yplus`` by the flat-plate
    estimate (the "low_re" treatment) and, keeping its wall-layer fraction, as many normal cells
    as the wall layer needs for a growth ratio <= ``max_growth``; named ``<level>_resolved``."""
    base = mesh_spec(level)
    mesh = replace(base, name=f"{base.name}_resolved", wall_yplus=yplus, yplus_calibration=1.0, yplus_exponent=1.0,
                   first_cell_height_c=None)
    h1 = mesh_first_cell_height(mesh, chord, reynolds, WALL_FUNCTIONS["low_re"])
    outer = mesh.farfield_chords * chord
    while _normal_grading(mesh, h1, outer, chord)["layer_ratio"] > max_growth:
        mesh = replace(mesh, normal=mesh.normal + 4)
    return mesh


def _normal_grading(mesh: MeshSpec, h1: float, outer: float, chord: float) -> dict:
    """Normal direction: a wall layer of ``wall_layer_c`` chords resolved with a mild growth (the
    boundary layer and the separated shear layer), then a faster growth to the far field at
    ``outer``; the layer holds its cells at h1 or more (1.5 x: a growth of about 2% per cell at least)."""
    n_layer = max(2, round(mesh.wall_layer_fraction * mesh.normal))
    layer = (mesh.wall_layer_c * chord if mesh.wall_layer_c is not None else max(0.2 * chord, 1.5 * n_layer * h1))
    layer_ratio = geometric_ratio(layer, n_layer, h1)
    outer_first = h1 * layer_ratio ** n_layer
    outer_ratio = geometric_ratio(outer - layer, mesh.normal - n_layer, outer_first)
    expansion = (f"(({layer / outer:.8g} {n_layer / mesh.normal:.8g} {layer_ratio ** (n_layer - 1):.8g}) "
                 f"({1 - layer / outer:.8g} {1 - n_layer / mesh.normal:.8g} "
                 f"{outer_ratio ** (mesh.normal - n_layer - 1):.8g}))")
    return {"expansion": expansion, "cells": n_layer, "layer": layer, "layer_ratio": layer_ratio,
            "outer_ratio": outer_ratio}


def _wake_last_cell(mesh: MeshSpec, chord: float, outer: float) -> float:
    """Length (m) of the last wake cell at the outflow."""
    te_cell = mesh.trailing_edge_ratio * (1 - mesh.split_x_c) * chord / mesh.surface_rear
    return te_cell * geometric_ratio(outer, mesh.wake, te_cell) ** (mesh.wake - 1)


def _c_grid_blocks(mesh: MeshSpec, chord: float, outer: float, normal_expansion: str,
                   outflow_expansion: str | None = None) -> tuple[list, float]:
    """The six blocks (vertices, cells (x1 x2), grading (x1 x2)) and the trailing-edge cell (m).

    x1 x x2 = +z.  Along the surface and the wake line the cells cluster at LE and TE (LE and TE
    cells are fractions of the mean cell of their segment); on the far-field edge they are
    uniform (clustering there only makes needle cells of aspect ratio ~1000 that destabilise the
    steady solver).  A grading is (inner, outer): the edge on the section/wake line and the
    far-field edge; the wake blocks' normal edges are (trailing edge, outflow), the outflow one
    ``outflow_expansion`` (a blockMesh grading; default: the same as at the trailing edge)."""
    front_expansion = _mean_to_end_expansion(mesh.surface_front, mesh.leading_edge_ratio)
    rear_expansion = 1.0 / _mean_to_end_expansion(mesh.surface_rear, mesh.trailing_edge_ratio)
    te_cell = mesh.trailing_edge_ratio * (1 - mesh.split_x_c) * chord / mesh.surface_rear
    wake_expansion = _expansion_for_ends(outer, mesh.wake, te_cell)
    nf, nr, nw, nn = mesh.surface_front, mesh.surface_rear, mesh.wake, mesh.normal
    n_grading = (normal_expansion, normal_expansion)
    w_grading = (normal_expansion, outflow_expansion or normal_expansion)
    blocks = [
        ((0, 1, 5, 4), (nf, nn), ((front_expansion, 1.0), n_grading)),  # upper front
        ((1, 2, 6, 5), (nr, nn), ((rear_expansion, 1.0), n_grading)),  # upper rear
        ((2, 9, 10, 6), (nw, nn), ((wake_expansion, 1.0), w_grading)),  # upper wake
        ((0, 4, 7, 3), (nn, nf), (n_grading, (front_expansion, 1.0))),  # lower front
        ((3, 7, 8, 2), (nn, nr), (n_grading, (rear_expansion, 1.0))),  # lower rear
        ((2, 8, 11, 9), (nn, nw), (w_grading, (wake_expansion, 1.0))),  # lower wake
    ]
    return blocks, te_cell


def _block_mesh_text(section, mesh: MeshSpec, chord: float, outer: float, vertices: list, blocks: list) -> str:
    """The blockMeshDict body: vertices (z = 0 and the span), hex blocks, spline edges through the
    section and far-field arcs, and the aerofoil, farfield and frontAndBack patches."""
    c, xs, dz, n = chord, mesh.split_x_c, SPAN_CHORDS * chord, len(vertices)

    def vertex_line(i, x, y, z):
        return f"    ({x:.10g} {y:.10g} {z:.10g})  // {i}"

    lines = ["scale 1;", "", "vertices", "("]
    lines += [vertex_line(i, x, y, 0.0) for i, (x, y) in enumerate(vertices)]
    lines += [vertex_line(i + n, x, y, dz) for i, (x, y) in enumerate(vertices)]
    lines += [");", "", "blocks", "("]
    for verts, (a, b), ((a_in, a_out), (b_in, b_out)) in blocks:
        ids = " ".join(str(v) for v in verts) + " " + " ".join(str(v + n) for v in verts)
        # edgeGrading order: x1 edges 0-1 3-2 7-6 4-5, x2 edges 0-3 1-2 5-6 4-7, x3 edges
        # (edges 0-1, 4-5 and 0-3, 4-7 lie on the inner side: section, wake line, or LE line)
        grading = [a_in, a_out, a_out, a_in, b_in, b_out, b_out, b_in, 1, 1, 1, 1]
        text = " ".join(g if isinstance(g, str) else f"{g:.8g}" for g in grading)
        lines.append(f"    hex ({ids}) ({a} {b} 1) edgeGrading ({text})")
    lines += [");", "", "edges", "("]
    # spline edges through the section, dense control points clustered at LE and TE
    s = np.linspace(0.0, 1.0, 82)[1:-1]
    front_x = xs * (1 - np.cos(0.5 * math.pi * s))
    rear_x = xs + (1 - xs) * 0.5 * (1 - np.cos(math.pi * s))
    for (a, b), x, upper in (((0, 1), front_x, True), ((1, 2), rear_x, True),
                             ((0, 3), front_x, False), ((3, 2), rear_x, False)):
        points = section.surface(x, upper) * c
        for offset, z in ((0, 0.0), (n, dz)):
            inner = " ".join(f"({px:.10g} {py:.10g} {z:.10g})" for px, py in points)
            lines.append(f"    spline {a + offset} {b + offset} ({inner})")
    for b, sign in ((5, 1.0), (7, -1.0)):
        mid = (xs * c - outer / math.sqrt(2), sign * outer / math.sqrt(2))
        for offset, z in ((0, 0.0), (n, dz)):
            lines.append(f"    arc {4 + offset} {b + offset} ({mid[0]:.10g} {mid[1]:.10g} {z:.10g})")
    lines += [");", "", "boundary", "("]

    def faces(pairs):
        return "\n".join(f"            ({a} {b} {b + n} {a + n})" for a, b in pairs)

    lines += ["    aerofoil", "    {", "        type wall;", "        faces", "        (",
              faces([(0, 1), (1, 2), (0, 3), (3, 2)]), "        );", "    }"]
    lines += ["    farfield", "    {", "        type patch;", "        faces", "        (",
              faces([(4, 5), (5, 6), (6, 10), (10, 9), (4, 7), (7, 8), (8, 11), (11, 9)]), "        );", "    }"]
    front_back = [f"            ({' '.join(str(v) for v in verts)})" for verts, _, _ in blocks]
    front_back += [f"            ({' '.join(str(v + n) for v in verts)})" for verts, _, _ in blocks]
    lines += ["    frontAndBack", "    {", "        type empty;", "        faces", "        (", *front_back,
              "        );", "    }", ");", "", "mergePatchPairs ();"]
    return "\n".join(lines) + "\n"


def block_mesh_dict(section: Naca4 | CoordinateSection, mesh: MeshSpec, chord: float, reynolds: float,
                    wall: str | WallFunction = DEFAULT_WALL_FUNCTION) -> tuple[str, dict]:
    """blockMeshDict text of the C-grid and a dict describing the mesh (cells, h1, gradings, the
    first-cell sizing and the y+ estimate of the wall function ``wall``)."""
    c = chord
    R = mesh.farfield_chords * c
    xs = mesh.split_x_c
    law = wall if isinstance(wall, WallFunction) else wall_function(wall)
    h1 = mesh_first_cell_height(mesh, chord, reynolds, law)
    upper_split, lower_split = section.surface([xs], True)[0] * c, section.surface([xs], False)[0] * c
    vertices = [(0.0, 0.0), tuple(upper_split), (c, 0.0), tuple(lower_split),
                (xs * c - R, 0.0), (upper_split[0], R), (c, R), (lower_split[0], -R), (c, -R),
                (c + R, 0.0), (c + R, R), (c + R, -R)]
    normal = _normal_grading(mesh, h1, R, c)
    outflow = None
    if law.resolved and mesh.wake_outflow_cell_c is not None:  # one grading from the outflow cell
        outflow = _expansion_for_ends(R, mesh.normal, mesh.wake_outflow_cell_c * c)
    elif law.resolved:  # a wall cell carried down the wake line to the outflow would be a needle there
        last_wake_cell = _wake_last_cell(mesh, c, R)
        outflow = _normal_grading(mesh, max(h1, last_wake_cell / RESOLVED_WAKE_ASPECT_RATIO), R, c)["expansion"]
    blocks, te_cell = _c_grid_blocks(mesh, c, R, normal["expansion"], outflow)
    text = _block_mesh_text(section, mesh, c, R, vertices, blocks)
    info = {**section.describe(), "cells": mesh.cells, "first_cell_height_m": h1, "first_cell_height_c": h1 / c,
            "farfield_chords": mesh.farfield_chords, "span_m": SPAN_CHORDS * c,
            "leading_edge_cell_c": mesh.leading_edge_ratio * xs / mesh.surface_front, "trailing_edge_cell_c": te_cell / c,
            "wall_layer_c": normal["layer"] / c, "wall_layer_cells": normal["cells"],
            "wall_layer_growth_ratio": normal["layer_ratio"],
            "normal_growth_ratio_outside_layer": normal["outer_ratio"],
            "wake_growth_ratio": geometric_ratio(R, mesh.wake, te_cell),
            # how h1 was chosen (a given height, or a target mean y+ and the law it was sized with)
            "first_cell_sizing": ({"first_cell_height_c": mesh.first_cell_height_c}
                                  if mesh.first_cell_height_c is not None else
                                  {"target_mean_yplus": mesh.wall_yplus,
                                   "coefficient": law.coefficient if mesh.yplus_calibration is None
                                   else mesh.yplus_calibration,
                                   "exponent": law.exponent if mesh.yplus_exponent is None else mesh.yplus_exponent}),
            # the estimate of the mean wall y+ of this h1 under the wall function's calibrated law
            "yplus_estimate": float(yplus_estimate(reynolds, h1, c, 1.0, law.coefficient, law.exponent)),
            "yplus_law": law.law(),
            "yplus_flat_plate_range": [float(flat_plate_yplus(reynolds, h1, c, 1.0)),
                                       float(flat_plate_yplus(reynolds, h1, c, 0.05))]}
    return text, info
