"""Two-dimensional URANS of a pitching aerofoil with OpenFOAM, as data for the GK identification.

Engine: OpenFOAM v1912 from the Debian packages (``apt-get install -y openfoam``), found by
:func:`find_openfoam` (programs on the PATH, ``WM_PROJECT_DIR=/usr/share/openfoam``).  Nothing
else in gkflight needs it.

Case (:class:`CfdRun`, written by :func:`write_case` from the dictionary templates of
``cases/cfd/templates``):

* geometry: a NACA 4-digit section (closed trailing edge) or a Selig/Lednicer coordinate
  file (:mod:`gkflight.identification.section_geometry`);
* mesh: a structured C-grid of six blockMesh blocks (upper/lower x front/rear/wake) with
  spline edges through the section, far field at ``farfield_chords`` chords; the first-cell
  height h1 follows from a target mean wall y+ with the flat-plate skin friction
  c_f = 0.026 Re_c^(-1/7) (Schlichting) calibrated on measured runs per wall function
  (:data:`WALL_FUNCTIONS`): y+_mean = a (y+_fp)^b,  y+_fp = (h1 / 2) U sqrt(c_f / 2) / nu
  (:func:`yplus_estimate`; Spalding: a = 1.477, b = 0.85);
* physics: incompressible k-omega SST, wall functions (nutUSpaldingWallFunction by default,
  or nutkWallFunction; kqRWallFunction, omegaWallFunction),
  free-stream far field; steady angles with simpleFoam, pitching with pimpleFoam and a
  solid-body rotation of the whole mesh about the quarter chord,
  alpha(t) = alpha_mean + amplitude sin(omega t) (the project's :class:`PitchingMotion`);
* output: ``forceCoeffs`` (c_l, c_d in wind axes, c_m about c/4 positive nose-up), ``yPlus``.

:func:`run_case` meshes (blockMesh, checkMesh), runs (serial, or decomposePar + mpirun), keeps
the log, and resumes from the latest written time; :func:`read_force_history` reads the
forces of all restarts; :func:`cycle_record` phase-averages the cycles after the first into
a one-cycle periodic :class:`TimeHistory`; :func:`write_record` writes it as ``NAME.csv`` with
the sidecar ``NAME.meta.json`` that :func:`gkflight.identification.data.read_record` and
``gkflight identify-transient`` read.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import threading
import time as clock
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from gkflight.dynamics.pitching import PitchingMotion
from gkflight.identification.data import TimeHistory, read_openfoam_force_coefficients, write_record_metadata
from gkflight.identification.section_geometry import (CoordinateSection, Naca4, SectionFileError,  # noqa: F401
                                                      distance_to_polyline, is_coordinate_file, section_geometry)

INSTALL_HINT = "apt-get install -y openfoam   (Debian/Ubuntu package, OpenFOAM v1912)"
KINEMATIC_VISCOSITY_AIR = 1.5e-5  # m^2/s
REYNOLDS_RANGE = (5e4, 5e6)
WALL_FUNCTION_YPLUS_RANGE = (30.0, 300.0)
PROJECT_DIR_CANDIDATES = ("/usr/share/openfoam", "/usr/lib/openfoam/openfoam", "/opt/openfoam")
SPAN_CHORDS = 0.1  # thickness of the one-cell-deep 2-D mesh, in chords
CASE_SPEC = "case.json"
FINISHED_MARK = "finished.json"


class OpenFoamNotFound(RuntimeError):
    """OpenFOAM is not installed (or not usable); the message gives the install command."""


class CfdRunError(RuntimeError):
    """An OpenFOAM program failed; the message names the case, program and log file."""


# ----------------------------------------------------------------------------------------
# engine
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OpenFoam:
    """A usable OpenFOAM installation: its project directory and the environment to run it."""

    project_dir: Path
    bin_dir: Path
    environment: dict = field(repr=False, default_factory=dict)

    def program(self, name: str) -> str:
        path = self.bin_dir / name
        if not path.exists():
            raise OpenFoamNotFound(f"OpenFOAM program {name!r} not found in {self.bin_dir}; install with: "
                                   f"{INSTALL_HINT}")
        return str(path)

    @property
    def version(self) -> str:
        """WM_PROJECT_VERSION from ``etc/bashrc`` (e.g. v1912), or "unknown"."""
        bashrc = self.project_dir / "etc" / "bashrc"
        match = re.search(r"WM_PROJECT_VERSION=(\S+)", bashrc.read_text(errors="replace")) if bashrc.exists() else None
        return match.group(1) if match else "unknown"


def find_openfoam() -> OpenFoam:
    """Locate OpenFOAM: ``blockMesh`` and ``pimpleFoam`` on the PATH (or in $FOAM_APPBIN) and a
    project directory with ``etc/controlDict`` ($WM_PROJECT_DIR or a standard place).

    Raises :class:`OpenFoamNotFound` with the install command when absent.
    """
    search = [os.environ.get("FOAM_APPBIN", ""), *os.environ.get("PATH", "").split(os.pathsep)]
    bin_dir = next((Path(d) for d in search if d and (Path(d) / "pimpleFoam").exists()
                    and (Path(d) / "blockMesh").exists()), None)
    candidates = [os.environ.get("WM_PROJECT_DIR", ""), *PROJECT_DIR_CANDIDATES]
    project = next((Path(d) for d in candidates if d and (Path(d) / "etc" / "controlDict").exists()), None)
    if bin_dir is None or project is None:
        missing = "the programs blockMesh/pimpleFoam" if bin_dir is None else "its etc/controlDict"
        raise OpenFoamNotFound(f"OpenFOAM not found ({missing} missing); the CFD study needs it. Install with: "
                               f"{INSTALL_HINT}")
    environment = dict(os.environ)
    environment.update({"WM_PROJECT_DIR": str(project), "FOAM_SIGFPE": "true",
                        # Debian's Open MPI refuses root without these (containers run as root)
                        "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
                        "OMPI_MCA_btl_vader_single_copy_mechanism": "none",
                        # waiting ranks yield the core (the machine may be shared or oversubscribed)
                        "OMPI_MCA_mpi_yield_when_idle": "1"})
    return OpenFoam(project, bin_dir, environment)


def openfoam_available() -> bool:
    try:
        find_openfoam()
        return True
    except OpenFoamNotFound:
        return False


# ----------------------------------------------------------------------------------------
# mesh
# ----------------------------------------------------------------------------------------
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
WALL_FUNCTIONS = {
    "spalding": WallFunction("spalding", "nutUSpaldingWallFunction", 1.477, 0.85,
                             "Spalding's law of the wall, viscous sublayer to log layer (y+-insensitive)"),
    "log": WallFunction("log", "nutkWallFunction", 1.592, 0.74,
                        "log law from k (nutkWallFunction), laminar below y+ = 11"),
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


def mesh_spec(level) -> MeshSpec:
    if isinstance(level, MeshSpec):
        return level
    if level not in MESH_LEVELS:
        raise ValueError(f"unknown mesh level {level!r}: choose one of {', '.join(MESH_LEVELS)}")
    return MESH_LEVELS[level]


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


def block_mesh_dict(section: Naca4 | CoordinateSection, mesh: MeshSpec, chord: float, reynolds: float,
                    wall: str | WallFunction = DEFAULT_WALL_FUNCTION) -> tuple[str, dict]:
    """blockMeshDict text of the C-grid and a dict describing the mesh (cells, h1, gradings, the
    first-cell sizing and the y+ estimate of the wall function ``wall``)."""
    c = chord
    R = mesh.farfield_chords * c
    xs = mesh.split_x_c
    dz = SPAN_CHORDS * c
    law = wall if isinstance(wall, WallFunction) else wall_function(wall)
    h1 = mesh_first_cell_height(mesh, chord, reynolds, law)
    upper_split, lower_split = section.surface([xs], True)[0] * c, section.surface([xs], False)[0] * c
    vertices = [(0.0, 0.0), tuple(upper_split), (c, 0.0), tuple(lower_split),
                (xs * c - R, 0.0), (upper_split[0], R), (c, R), (lower_split[0], -R), (c, -R),
                (c + R, 0.0), (c + R, R), (c + R, -R)]
    n = len(vertices)
    # surface gradings: LE and TE cells are fractions of the mean cell of their segment
    front_expansion = _mean_to_end_expansion(mesh.surface_front, mesh.leading_edge_ratio)
    rear_expansion = 1.0 / _mean_to_end_expansion(mesh.surface_rear, mesh.trailing_edge_ratio)
    rear_length = (1 - xs) * c
    te_cell = mesh.trailing_edge_ratio * rear_length / mesh.surface_rear
    wake_expansion = _expansion_for_ends(R, mesh.wake, te_cell)
    # normal direction: a wall layer of ``wall_layer_c`` chords resolved with a mild growth
    # (the boundary layer and the separated shear layer), then a faster growth to the far field
    n_layer = max(2, round(mesh.wall_layer_fraction * mesh.normal))
    # the layer must hold its cells at h1 or more (1.5 x: a growth of about 2% per cell at least)
    layer = (mesh.wall_layer_c * c if mesh.wall_layer_c is not None else max(0.2 * c, 1.5 * n_layer * h1))
    layer_ratio = geometric_ratio(layer, n_layer, h1)
    outer_first = h1 * layer_ratio ** n_layer
    outer_ratio = geometric_ratio(R - layer, mesh.normal - n_layer, outer_first)
    normal_expansion = (f"(({layer / R:.8g} {n_layer / mesh.normal:.8g} {layer_ratio ** (n_layer - 1):.8g}) "
                        f"({1 - layer / R:.8g} {1 - n_layer / mesh.normal:.8g} "
                        f"{outer_ratio ** (mesh.normal - n_layer - 1):.8g}))")
    nf, nr, nw, nn = mesh.surface_front, mesh.surface_rear, mesh.wake, mesh.normal
    # (vertices, cells (x1 x2), grading (x1 x2)); x1 x x2 = +z.  Along the surface and the wake
    # line the cells cluster at LE and TE; on the far-field edge they are uniform (clustering
    # there only makes needle cells of aspect ratio ~1000 that destabilise the steady solver).
    # A grading is (inner, outer): the edge on the section/wake line and the far-field edge.
    n_grading = (normal_expansion, normal_expansion)
    blocks = [
        ((0, 1, 5, 4), (nf, nn), ((front_expansion, 1.0), n_grading)),  # upper front
        ((1, 2, 6, 5), (nr, nn), ((rear_expansion, 1.0), n_grading)),  # upper rear
        ((2, 9, 10, 6), (nw, nn), ((wake_expansion, 1.0), n_grading)),  # upper wake
        ((0, 4, 7, 3), (nn, nf), (n_grading, (front_expansion, 1.0))),  # lower front
        ((3, 7, 8, 2), (nn, nr), (n_grading, (rear_expansion, 1.0))),  # lower rear
        ((2, 8, 11, 9), (nn, nw), (n_grading, (wake_expansion, 1.0))),  # lower wake
    ]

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
        mid = (xs * c - R / math.sqrt(2), sign * R / math.sqrt(2))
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
    info = {**section.describe(), "cells": mesh.cells, "first_cell_height_m": h1, "first_cell_height_c": h1 / c,
            "farfield_chords": mesh.farfield_chords, "span_m": dz, "leading_edge_cell_c": mesh.leading_edge_ratio * xs / mesh.surface_front, "trailing_edge_cell_c": te_cell / c,
            "wall_layer_c": layer / c, "wall_layer_cells": n_layer, "wall_layer_growth_ratio": layer_ratio,
            "normal_growth_ratio_outside_layer": outer_ratio,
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
    return "\n".join(lines) + "\n", info


# ----------------------------------------------------------------------------------------
# the run: section, flow, motion, mesh, solver settings
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CfdRun:
    """One 2-D case: a steady angle (``alpha_deg``) or a pitching ``motion`` of the section.

    The airspeed follows from Re, chord and the kinematic viscosity, U = Re nu / c; a
    motion must carry that chord and airspeed (build runs with :func:`pitching_run` and
    :func:`steady_run`).  Pitching runs last ``cycles`` periods from uniform flow at
    alpha_mean (the first cycle is start-up and discarded by :func:`cycle_record`).

    Time step (pimpleFoam, adjustable): dt <= min(T / ``min_steps_per_cycle``,
    ``max_step_convective`` c / U) and Courant number <= ``max_courant``; the PIMPLE loop
    (``outer_correctors`` outer iterations, under-relaxed) keeps Co ~ 20 stable in the thin
    wall cells at the leading edge, where a Co-5 limit alone forced 350 steps per c / U.
    """

    section: str = "naca0012"
    reynolds: float = 3e5
    chord: float = 0.25
    mesh: MeshSpec = MESH_LEVELS["coarse"]
    motion: PitchingMotion | None = None
    alpha_deg: float | None = None
    cycles: float = 3.0
    steady_iterations: int = 1000
    max_courant: float = 20.0
    min_steps_per_cycle: int = 400
    max_step_convective: float = 0.02  # time step <= this x c / U
    outer_correctors: int = 3
    kinematic_viscosity: float = KINEMATIC_VISCOSITY_AIR
    turbulence_intensity: float = 0.005
    viscosity_ratio: float = 10.0
    #: aerofoil wall treatment, a key of WALL_FUNCTIONS ("spalding": nutUSpaldingWallFunction)
    wall_function: str = DEFAULT_WALL_FUNCTION
    #: False only to re-run a mesh sized before the y+ calibration (FLAT_PLATE_WALL_CELL,
    #: measured mean y+ about 22); not part of the case (to_dict drops it)
    check_wall_yplus: bool = True

    def __post_init__(self):
        object.__setattr__(self, "mesh", mesh_spec(self.mesh))
        if is_coordinate_file(self.section):  # a coordinate file: its absolute path (the case may run elsewhere)
            object.__setattr__(self, "section", str(Path(self.section).expanduser().resolve()))
        self.geometry  # unknown section or bad coordinate file -> ValueError naming it
        low, high = REYNOLDS_RANGE
        if not (math.isfinite(self.reynolds) and low <= self.reynolds <= high):
            raise ValueError(f"CfdRun.reynolds must be in {low:.0e}..{high:.0e} (2-D URANS with wall functions), "
                             f"got {self.reynolds!r}")
        for key in ("chord", "kinematic_viscosity", "cycles", "max_courant", "turbulence_intensity",
                    "viscosity_ratio", "max_step_convective"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CfdRun.{key} must be finite and > 0, got {value!r}")
        if (self.motion is None) == (self.alpha_deg is None):
            raise ValueError("CfdRun needs exactly one of motion (pitching) and alpha_deg (steady)")
        if self.motion is not None:
            if not (math.isclose(self.motion.chord, self.chord, rel_tol=1e-9)
                    and math.isclose(self.motion.airspeed, self.airspeed, rel_tol=1e-9)):
                raise ValueError(f"CfdRun.motion has chord {self.motion.chord:g} m and airspeed "
                                 f"{self.motion.airspeed:g} m/s, but the run has chord {self.chord:g} m and "
                                 f"U = Re nu / c = {self.airspeed:g} m/s (build it with pitching_run)")
        elif not -30.0 <= self.alpha_deg <= 40.0:
            raise ValueError(f"CfdRun.alpha_deg must be in -30..40 deg for a steady run, got {self.alpha_deg!r}")
        if self.steady_iterations < 10 or self.min_steps_per_cycle < 20 or self.outer_correctors < 1:
            raise ValueError("CfdRun: steady_iterations >= 10, min_steps_per_cycle >= 20 and outer_correctors "
                             ">= 1 are required")
        law = wall_function(self.wall_function)  # unknown name -> ValueError
        for key, (lo, hi) in (("yplus_calibration", (0.1, 10.0)), ("yplus_exponent", (0.3, 1.5))):
            value = getattr(self.mesh, key)
            if value is not None and not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"MeshSpec.{key} must be in {lo:g}..{hi:g}, got {value!r}")
        yplus = self.yplus_estimate
        lo, hi = WALL_FUNCTION_YPLUS_RANGE
        if self.check_wall_yplus and not lo <= yplus <= hi:
            raise ValueError(f"mesh {self.mesh.name!r}: first-cell y+ estimate {yplus:.3g} (calibrated mean wall y+ of "
                             f"the {law.name!r} wall function, {law.coefficient:g} (flat-plate y+)^{law.exponent:g}; "
                             f"Re {self.reynolds:g}, "
                             f"first cell {self.first_cell_height / self.chord:.3g} chord) is outside {lo:g}..{hi:g}, "
                             f"the range of the wall functions; change MeshSpec.wall_yplus or first_cell_height_c")

    @property
    def geometry(self) -> Naca4 | CoordinateSection:
        return section_geometry(self.section)

    @property
    def airspeed(self) -> float:
        return self.reynolds * self.kinematic_viscosity / self.chord

    @property
    def semichord(self) -> float:
        return 0.5 * self.chord

    @property
    def first_cell_height(self) -> float:
        return mesh_first_cell_height(self.mesh, self.chord, self.reynolds, self.wall_function)

    @property
    def wall(self) -> WallFunction:
        return wall_function(self.wall_function)

    @property
    def yplus_estimate(self) -> float:
        """Mean wall y+ estimated with the calibrated law of the run's wall function."""
        law = self.wall
        return float(yplus_estimate(self.reynolds, self.first_cell_height, self.chord, 1.0, law.coefficient,
                                    law.exponent))

    @property
    def steady(self) -> bool:
        return self.motion is None

    @property
    def mean_alpha_deg(self) -> float:
        return self.alpha_deg if self.steady else self.motion.alpha_mean_deg

    @property
    def end_time(self) -> float:
        return float(self.steady_iterations) if self.steady else self.cycles * self.motion.period

    @property
    def name(self) -> str:
        if self.steady:
            return f"steady_alpha{self.alpha_deg:+06.2f}_{self.mesh.name}"
        m = self.motion
        return (f"pitch_{m.alpha_mean_deg:g}pm{m.alpha_amplitude_deg:g}_k{m.reduced_frequency:.4f}_"
                f"{self.mesh.name}")

    def to_dict(self) -> dict:
        """The run's fields that matter for its kind (a steady run has no cycles or time step)."""
        data = asdict(self)
        data.pop("check_wall_yplus")  # a validation switch, not the case
        unused = (PITCHING_ONLY_FIELDS if self.steady else ("steady_iterations",))
        for key in unused:
            data.pop(key)
        data["airspeed_m_s"] = self.airspeed
        if isinstance(self.geometry, CoordinateSection):  # the file's content, not only its name
            data["section_sha256"] = self.geometry.sha256
        return data


PITCHING_ONLY_FIELDS = ("cycles", "max_courant", "min_steps_per_cycle", "outer_correctors", "max_step_convective")


def pitching_run(reduced_frequency: float, *, alpha_mean_deg: float = 15.0, alpha_amplitude_deg: float = 10.0,
                 reynolds: float = 3e5, chord: float = 0.25, kinematic_viscosity: float = KINEMATIC_VISCOSITY_AIR,
                 **options) -> CfdRun:
    """A pitching case; its :class:`PitchingMotion` has the run's chord and U = Re nu / c."""
    if not (math.isfinite(reduced_frequency) and reduced_frequency > 0):
        raise ValueError(f"reduced frequency k must be > 0, got {reduced_frequency!r}")
    if not (math.isfinite(reynolds) and REYNOLDS_RANGE[0] <= reynolds <= REYNOLDS_RANGE[1]):
        raise ValueError(f"Reynolds number must be in {REYNOLDS_RANGE[0]:.0e}..{REYNOLDS_RANGE[1]:.0e}, got {reynolds!r}")
    motion = PitchingMotion(alpha_mean_deg, alpha_amplitude_deg, reduced_frequency, chord=chord,
                            airspeed=reynolds * kinematic_viscosity / chord)
    return CfdRun(reynolds=reynolds, chord=chord, motion=motion, kinematic_viscosity=kinematic_viscosity, **options)


def steady_run(alpha_deg: float, **options) -> CfdRun:
    return CfdRun(alpha_deg=alpha_deg, **options)


# ----------------------------------------------------------------------------------------
# case writer
# ----------------------------------------------------------------------------------------
def _vector(v) -> str:
    return "(" + " ".join(f"{x:.10g}" for x in v) + ")"


def _header(cls: str, obj: str) -> str:
    return ("FoamFile\n{\n    version     2.0;\n    format      ascii;\n"
            f"    class       {cls};\n    object      {obj};\n}}\n"
            "// Written by gkflight (identification/openfoam.py).\n\n")


def _fill(template: str, values: dict, source: Path) -> str:
    def substitute(match):
        key = match.group(1)
        if key not in values:
            raise KeyError(f"{source}: template placeholder @{key}@ has no value")
        return str(values[key])
    return re.sub(r"@(\w+)@", substitute, template)


FIELD_FILES = {"U": "volVectorField", "p": "volScalarField", "k": "volScalarField", "omega": "volScalarField",
               "nut": "volScalarField"}


def write_case(run: CfdRun, case_dir, templates, processes: int = 1) -> dict:
    """Write the OpenFOAM case of ``run`` into ``case_dir`` from the dictionary ``templates``
    folder (``cases/cfd/templates``); returns the mesh description.  ``case.json`` records the run."""
    case = Path(case_dir)
    templates = Path(templates)
    if not templates.is_dir():
        raise FileNotFoundError(f"CFD template folder not found: {templates}")
    for sub in ("0", "constant", "system"):
        (case / sub).mkdir(parents=True, exist_ok=True)
    U = run.airspeed
    alpha = math.radians(run.mean_alpha_deg)
    wind = (math.cos(alpha), math.sin(alpha), 0.0)
    k = 1.5 * (run.turbulence_intensity * U) ** 2
    motion = run.motion
    period = None if motion is None else motion.period
    values = {
        "velocity": _vector([U * w for w in wind]), "k": f"{k:.8g}",
        "omega": f"{k / (run.viscosity_ratio * run.kinematic_viscosity):.8g}", "nu": f"{run.kinematic_viscosity:.8g}",
        "pitch_axis": _vector((0.25 * run.chord, 0.0, 0.0)),
        "lift_dir": _vector((-math.sin(alpha), math.cos(alpha), 0.0)), "drag_dir": _vector(wind),
        "airspeed": f"{U:.10g}", "chord": f"{run.chord:.10g}",
        "reference_area": f"{run.chord * SPAN_CHORDS * run.chord:.10g}",
        "subdomains": processes, "outer_correctors": run.outer_correctors, "nut_wall_function": run.wall.nut,
        "ddt": "steadyState" if run.steady else "Euler", "bounded": "bounded " if run.steady else "",
    }
    if run.steady:
        values.update(application="simpleFoam", end_time=run.steady_iterations, delta_t=1,
                      write_control="timeStep", write_interval=max(run.steady_iterations // 4, 1),
                      adjust_time_step="no", max_courant=1, max_delta_t=1)
    else:
        max_step = min(period / run.min_steps_per_cycle, run.max_step_convective * run.chord / U)
        values.update(application="pimpleFoam", end_time=f"{run.end_time:.10g}", delta_t=f"{max_step / 20:.6g}",
                      write_control="adjustableRunTime", write_interval=f"{period / 4:.10g}",
                      adjust_time_step="yes", max_courant=f"{run.max_courant:g}", max_delta_t=f"{max_step:.6g}",
                      minus_amplitude_deg=f"{-motion.alpha_amplitude_deg:.10g}",
                      omega_rad_s=f"{motion.angular_frequency:.10g}")
    files = {"0/U": "U", "0/p": "p", "0/k": "k", "0/omega": "omega", "0/nut": "nut",
             "constant/transportProperties": "transportProperties",
             "constant/turbulenceProperties": "turbulenceProperties", "system/fvSchemes": "fvSchemes",
             "system/fvSolution": "fvSolution.simple" if run.steady else "fvSolution.pimple",
             "system/controlDict": "controlDict", "system/decomposeParDict": "decomposeParDict"}
    if not run.steady:
        files["constant/dynamicMeshDict"] = "dynamicMeshDict"
    for target, name in files.items():
        source = templates / name
        if not source.is_file():
            raise FileNotFoundError(f"CFD template missing: {source}")
        obj = Path(target).name
        cls = FIELD_FILES.get(obj, "dictionary")
        (case / target).write_text(_header(cls, obj) + _fill(source.read_text(), values, source))
    text, info = block_mesh_dict(run.geometry, run.mesh, run.chord, run.reynolds, run.wall)
    (case / "system" / "blockMeshDict").write_text(_header("dictionary", "blockMeshDict") + text)
    spec = {"run": run.to_dict(), "mesh": info, "name": run.name}
    (case / CASE_SPEC).write_text(json.dumps(spec, indent=2) + "\n")
    return info


# ----------------------------------------------------------------------------------------
# runner
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CaseResult:
    """A finished case: its folder, run, force history and cost."""

    case_dir: Path
    run: CfdRun
    history: TimeHistory
    wall_time_s: float
    cells: int
    processes: int
    time_steps: int
    reused: bool
    yplus: dict | None = None  # measured wall y+ on the aerofoil (measured_yplus)


def _log_tail(path: Path, lines: int = 15) -> str:
    if not path.exists():
        return "(no log)"
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def _last_time(path: Path) -> float | None:
    """Latest ``Time = t`` in a solver log (read from its end)."""
    if not path.exists():
        return None
    with open(path, "rb") as handle:
        handle.seek(0, os.SEEK_END)
        handle.seek(max(0, handle.tell() - 20000))
        tail = handle.read().decode(errors="replace")
    times = re.findall(r"^Time = ([-+0-9.eE]+)", tail, re.MULTILINE)
    return float(times[-1]) if times else None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _execute(engine: OpenFoam, args: list, case: Path, log_name: str, niceness: int, progress=None,
             end_time: float | None = None, label: str = "") -> None:
    """Run one OpenFOAM program in ``case`` appending to ``log_name``; progress every ~10 s.

    Ctrl-C terminates the program's process group and re-raises (the case stays resumable)."""
    log_path = case / log_name
    command = (["nice", "-n", str(niceness)] if niceness > 0 else []) + args
    with open(log_path, "a") as log:
        log.write(f"\n// gkflight: {' '.join(command)} ({clock.strftime('%Y-%m-%d %H:%M:%S')})\n")
        log.flush()
        process = subprocess.Popen(command, cwd=case, stdout=log, stderr=subprocess.STDOUT, env=engine.environment,
                                   start_new_session=True)
        started = clock.monotonic()
        previous_handler = None
        if threading.current_thread() is threading.main_thread():  # kill -TERM: stop the program too
            previous_handler = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            last_report = started
            while process.poll() is None:
                clock.sleep(0.5)
                if progress is not None and end_time and clock.monotonic() - last_report >= 10.0:
                    last_report = clock.monotonic()
                    current = _last_time(log_path)
                    if current is not None:
                        progress(f"{label}: t = {current:.5g} / {end_time:.5g} ({100 * current / end_time:.0f}%), "
                                 f"{last_report - started:.0f} s")
        except BaseException:
            try:
                os.killpg(process.pid, signal.SIGTERM)
                process.wait(timeout=30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(process.pid, signal.SIGKILL)
            raise
        finally:
            if previous_handler is not None:
                signal.signal(signal.SIGTERM, previous_handler)
    if process.returncode != 0:
        raise CfdRunError(f"{case}: {Path(args[0]).name} failed (exit code {process.returncode}); log {log_path}; "
                          f"last lines:\n{_log_tail(log_path)}")


def check_mesh_report(log_text: str) -> tuple[bool, list[str]]:
    """(passed, failed-check lines) of a checkMesh log."""
    failures = [line.strip() for line in log_text.splitlines() if line.strip().startswith("***")]
    return ("Mesh OK." in log_text and not failures), failures


def _written_times(case: Path) -> list[float]:
    times = []
    for entry in case.iterdir():
        try:
            value = float(entry.name)
        except ValueError:
            continue
        if entry.is_dir() and value > 0:
            times.append(value)
    return sorted(times)


def _stored_run(spec_path: Path) -> dict | None:
    """The run of a case folder; cases written before the y+ calibration have no
    ``mesh.yplus_calibration`` / ``yplus_exponent``: their wall cell was the flat-plate sizing (1, 1);
    cases written before the choice of wall function have no ``wall_function``: "log"
    (nutkWallFunction)."""
    try:
        run = json.loads(spec_path.read_text())["run"]
        run["mesh"].setdefault("yplus_calibration", 1.0)
        run["mesh"].setdefault("yplus_exponent", 1.0)
        run.setdefault("wall_function", "log")
        return run
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _same_run(spec_path: Path, run: CfdRun) -> bool:
    return _stored_run(spec_path) == json.loads(json.dumps(run.to_dict()))


def _extends_run(spec_path: Path, run: CfdRun) -> bool:
    """True if the stored case is ``run`` with fewer cycles: it can be continued to more."""
    stored, wanted = _stored_run(spec_path), json.loads(json.dumps(run.to_dict()))
    if stored is None or run.steady or "cycles" not in stored:
        return False
    return stored["cycles"] < wanted["cycles"] and {**stored, "cycles": wanted["cycles"]} == wanted


def run_case(run: CfdRun, case_dir, templates, *, engine: OpenFoam | None = None, processes: int = 1,
             niceness: int = 0, progress=None) -> CaseResult:
    """Mesh, check and solve ``run`` in ``case_dir``; resume an interrupted case from its latest
    written time; reuse a finished one.  A folder holding a different run is an error.

    ``processes`` > 1 decomposes (method simple) and runs with mpirun.  ``progress`` is a
    callable receiving one-line messages.  Logs: ``log.blockMesh``, ``log.checkMesh``,
    ``log.<solver>`` (appended across restarts)."""
    engine = engine or find_openfoam()
    case = Path(case_dir)
    spec_path = case / CASE_SPEC
    say = progress or (lambda message: None)
    finished = case / FINISHED_MARK
    if spec_path.exists() and _extends_run(spec_path, run):  # more cycles of a case: continue it
        say(f"{run.name}: extending from {_stored_run(spec_path)['cycles']:g} to {run.cycles:g} cycles")
        finished.unlink(missing_ok=True)
    elif spec_path.exists() and not _same_run(spec_path, run):
        raise ValueError(f"{case}: holds a different CFD case ({spec_path}); use another folder or remove it")
    if finished.exists():
        mark = json.loads(finished.read_text())
        history = read_force_history(case, run)
        return CaseResult(case, run, history, mark["wall_time_s"], mark["cells"], mark["processes"],
                          mark["time_steps"], True, measured_yplus(case, run))
    if not spec_path.exists():
        if case.exists() and any(case.iterdir()):
            raise ValueError(f"{case}: folder is not empty and holds no {CASE_SPEC}; choose an empty folder")
        write_case(run, case, templates, processes)
    else:  # resuming: processes may differ from the first attempt
        write_case(run, case, templates, processes)
    timing_path = case / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {"wall_time_s": 0.0, "segments": []}
    if not (case / "constant" / "polyMesh" / "faces").exists():
        say(f"{run.name}: blockMesh ({run.mesh.cells} cells)")
        _execute(engine, [engine.program("blockMesh")], case, "log.blockMesh", niceness)
        _execute(engine, [engine.program("checkMesh")], case, "log.checkMesh", niceness)
        passed, failures = check_mesh_report((case / "log.checkMesh").read_text(errors="replace"))
        if not passed:
            raise CfdRunError(f"{case}: checkMesh failed: {'; '.join(failures) or 'no Mesh OK'} (log.checkMesh)")
    application = "simpleFoam" if run.steady else "pimpleFoam"
    solver = [engine.program(application)]
    if processes > 1:
        if not (case / "processor0").exists():
            _execute(engine, [engine.program("decomposePar"), "-force"], case, "log.decomposePar", niceness)
        solver = [shutil.which("mpirun", path=engine.environment.get("PATH")) or "mpirun", "-np", str(processes),
                  *solver, "-parallel"]
    start = clock.monotonic()
    resumed_from = max(_written_times(case), default=0.0)
    say(f"{run.name}: {application}{' (resumed at t = %.5g)' % resumed_from if resumed_from else ''}, "
        f"{processes} process(es)")
    try:
        _execute(engine, solver, case, f"log.{application}", niceness, progress, run.end_time, run.name)
    finally:
        elapsed = clock.monotonic() - start
        timing["wall_time_s"] += elapsed
        timing["segments"].append({"from": resumed_from, "wall_time_s": elapsed, "processes": processes})
        timing_path.write_text(json.dumps(timing, indent=2) + "\n")
    history = read_force_history(case, run)
    # OpenFOAM stops once t >= end - dt / 2: the last step may fall short by half a step
    last_step = 1.0 if run.steady else min(run.motion.period / run.min_steps_per_cycle,
                                             run.max_step_convective * run.chord / run.airspeed)
    if history.time[-1] < run.end_time - last_step:
        raise CfdRunError(f"{case}: {application} ended at t = {history.time[-1]:.6g} before {run.end_time:.6g}; "
                          f"log log.{application}")
    yplus = measured_yplus(case, run)
    mark = {"wall_time_s": timing["wall_time_s"], "cells": run.mesh.cells, "processes": processes,
            "time_steps": int(len(history)), "yplus": yplus, "end_time": float(history.time[-1])}
    finished.write_text(json.dumps(mark, indent=2) + "\n")
    for directory in case.glob("processor*"):  # results are in postProcessing; free the disk
        shutil.rmtree(directory, ignore_errors=True)
    return CaseResult(case, run, history, timing["wall_time_s"], run.mesh.cells, processes, len(history), False, yplus)


# ----------------------------------------------------------------------------------------
# readers
# ----------------------------------------------------------------------------------------
def force_files(case_dir) -> list[Path]:
    """``forceCoeffs`` outputs of every (re)start, oldest first."""
    root = Path(case_dir) / "postProcessing" / "forceCoeffs"
    files = [f for f in root.glob("*/*.dat") if f.name.startswith(("coefficient", "forceCoeffs"))]
    return sorted(files, key=lambda f: (float(f.parent.name), f.stat().st_mtime))


def read_force_history(case_dir, run: CfdRun) -> TimeHistory:
    """The forces of all restarts as one history; rows of a restart replace the later rows of
    the previous segment.  alpha(t) from the run's motion (or its steady angle)."""
    files = force_files(case_dir)
    if not files:
        raise FileNotFoundError(f"{case_dir}: no forceCoeffs output under postProcessing/forceCoeffs")

    def alpha_deg(t):
        if run.steady:
            return np.full_like(t, run.alpha_deg)
        return np.degrees(run.motion.alpha(t))

    pieces = []
    for path in files:
        record = read_openfoam_force_coefficients(path, alpha_deg=alpha_deg, semichord=run.semichord,
                                                  airspeed=run.airspeed, check_radians=False)
        pieces = [piece[piece["time"] < record.time[0]] for piece in pieces]
        pieces.append(_Rows(time=record.time, cl=record.cl, cd=record.cd, cm=record.cm))
    merged = {key: np.concatenate([piece[key] for piece in pieces]) for key in ("time", "cl", "cd", "cm")}
    frequency = None if run.steady else run.motion.angular_frequency / (2 * math.pi)
    return TimeHistory(time=merged["time"], alpha=np.radians(alpha_deg(merged["time"])), cl=merged["cl"],
                       cd=merged["cd"], cm=merged["cm"], frequency_hz=frequency,
                       reduced_frequency=None if run.steady else run.motion.reduced_frequency,
                       semichord=run.semichord, airspeed=run.airspeed, reynolds=run.reynolds,
                       source=str(Path(case_dir)), description=run.name)


class _Rows(dict):
    """Columns of one force file, sliceable by a boolean mask."""

    def __getitem__(self, key):
        if isinstance(key, np.ndarray):
            return _Rows({k: v[key] for k, v in self.items()})
        return dict.__getitem__(self, key)


def read_yplus_rows(case_dir) -> np.ndarray:
    """Rows (time, min, max, mean) of wall y+ on the aerofoil at every ``yPlus`` output of every
    (re)start, by time (a restart's rows replace the later rows of the previous segment)."""
    files = sorted((Path(case_dir) / "postProcessing" / "yPlus").glob("*/yPlus*.dat"),
                   key=lambda f: (float(f.parent.name), f.stat().st_mtime))
    rows = []
    for path in files:
        segment = [line.split() for line in path.read_text(errors="replace").splitlines()
                   if line.strip() and not line.startswith("#")]
        segment = [[float(v) for v in (r[0], *r[2:5])] for r in segment if len(r) >= 5 and r[1] == "aerofoil"]
        if segment:
            rows = [r for r in rows if r[0] < segment[0][0]] + segment
    return np.array(rows, dtype=float).reshape(-1, 4)


def measured_yplus(case_dir, run: CfdRun) -> dict | None:
    """Measured wall y+ of a case: the surface mean, min and max of the last output (a steady
    run) or averaged over the outputs after the first cycle (a pitching run: every quarter
    cycle); ``mean`` is the statistic the calibrated estimate predicts.  None without output."""
    rows = read_yplus_rows(case_dir)
    if not len(rows):
        return None
    chosen = rows[-1:] if run.steady else rows[rows[:, 0] > run.motion.period * (1 + 1e-6)]
    if not len(chosen):
        chosen = rows[-1:]
    return {"time": float(chosen[-1, 0]), "writes": int(len(chosen)), "min": float(chosen[:, 1].min()),
            "max": float(chosen[:, 2].max()), "mean": float(chosen[:, 3].mean()),
            "estimate": run.yplus_estimate}


# ----------------------------------------------------------------------------------------
# post-processing: steady coefficients, one-cycle records, sidecar metadata
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SteadyResult:
    """Coefficients of a steady run averaged over the last ``fraction`` of its iterations;
    ``cl_std`` measures how far the iterations are from a steady state (post-stall
    solutions oscillate)."""

    alpha_deg: float
    cl: float
    cd: float
    cm: float
    cl_std: float
    iterations: int


def steady_coefficients(history: TimeHistory, fraction: float = 0.25) -> SteadyResult:
    n = len(history)
    tail = slice(n - max(int(round(fraction * n)), 1), n)
    cm = history.cm if history.cm is not None else np.full(n, np.nan)
    return SteadyResult(float(np.degrees(history.alpha[0])), float(np.mean(history.cl[tail])),
                        float(np.mean(history.cd[tail])), float(np.mean(cm[tail])), float(np.std(history.cl[tail])),
                        n)


@dataclass(frozen=True)
class SteadyShapeFit:
    """Drag and moment shapes fitted to a steady sweep with the lift fit's p0 (see
    :func:`fit_drag_and_moment`); ``rms`` and ``max_error`` per coefficient on the fitted angles."""

    parameters: object  # AerofoilParameters
    rms: dict
    max_error: dict
    min_drag: float  # smallest c_d of the fitted model and of its attached and separated branches on the range


def fit_drag_and_moment(alpha, cd, cm, params, valid_alpha_deg=None) -> SteadyShapeFit:
    """c_d and c_m shapes from steady points, with p = p0(alpha) of ``params`` (the lift fit):

        C = p0 (E alpha + F) + (1 - p0) A sin(B |alpha - C| + D),  B, C of ``params`` kept,

    is linear in (E, F, A cos D, A sin D): one linear least-squares solve per coefficient, the
    global optimum (4 unknowns; the sweep needs >= 4 settled angles inside |alpha| <= 90 deg).
    Drag: all four >= 0 (non-negative least squares), so that both branches are >= 0 for
    0 <= alpha <= 90 deg and every p (B = 1, C = 0), as the quasistatic fit requires.  The
    trailing-edge branch (G, H) is kept: a sweep that stops short of 90 deg says nothing of it."""
    from gkflight.dynamics.aerofoil import CoefficientShape, mixed, p0

    alpha = np.asarray(alpha, dtype=float)
    if len(alpha) < 4 or np.any(np.abs(alpha) > math.pi / 2):
        raise ValueError(f"fit_drag_and_moment needs >= 4 angles within +-90 deg, got {np.degrees(alpha).round(2)}")
    p = np.asarray(p0(alpha, params), dtype=float)
    shapes, rms, max_error = {}, {}, {}
    for name, values in (("drag", np.asarray(cd, dtype=float)), ("moment", np.asarray(cm, dtype=float))):
        kept = getattr(params, name)
        unit = {"E": CoefficientShape(0, kept.B, kept.C, 0, 1, 0, 0, 0), "F": CoefficientShape(0, kept.B, kept.C, 0, 0, 1, 0, 0),
                "sin": CoefficientShape(1, kept.B, kept.C, 0, 0, 0, 0, 0),
                "cos": CoefficientShape(1, kept.B, kept.C, math.pi / 2, 0, 0, 0, 0)}
        basis = np.column_stack([np.asarray(mixed(alpha, p, shape, params), dtype=float) for shape in unit.values()])
        if name == "drag":
            from scipy.optimize import nnls

            E, F, a_sin, a_cos = nnls(basis, values)[0]
        else:
            (E, F, a_sin, a_cos), *_ = np.linalg.lstsq(basis, values, rcond=None)
        shapes[name] = CoefficientShape(float(math.hypot(a_sin, a_cos)), kept.B, kept.C, float(math.atan2(a_cos, a_sin)),
                                        float(E), float(F), kept.G, kept.H)
        error = basis @ [E, F, a_sin, a_cos] - values
        rms[name], max_error[name] = float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))
    fitted = params.replace(**shapes)
    low, high = valid_alpha_deg or (float(np.degrees(alpha.min())), float(np.degrees(alpha.max())))
    grid = np.radians(np.linspace(low, high, 2001))
    from gkflight.dynamics.aerofoil import attached, separated

    drag_values = [np.asarray(f(grid, fitted.drag, fitted), dtype=float) for f in (attached, separated)]
    drag_values.append(np.asarray(mixed(grid, p0(grid, fitted), fitted.drag, fitted), dtype=float))
    return SteadyShapeFit(fitted, rms, max_error, float(min(v.min() for v in drag_values)))


def cycle_record(history: TimeHistory, motion: PitchingMotion, discard_cycles: int = 1,
                 samples: int = 128, average_last: int | None = None) -> tuple[TimeHistory, float]:
    """Phase average of the complete cycles after the first ``discard_cycles`` (start-up from
    uniform flow; with ``average_last``, only the last that many of them), sampled at
    t_n = n / (N f), n < N: a periodic one-cycle record.

    Returns the record and the cycle-to-cycle spread: max |c_l| difference between the last
    two averaged cycles (0 if only one cycle is averaged)."""
    period = motion.period
    # a run may end half a time step short of its last period; the last phase sample lies
    # T/128 before the period's end, so 0.5% of a period is tolerated without extrapolation
    complete = int(math.floor(history.time[-1] / period + 0.005))
    cycles = list(range(discard_cycles, complete))[-average_last if average_last else None:]
    if not cycles:
        raise ValueError(f"{history.source}: {history.time[-1] / period:.3g} cycles simulated; need more than "
                         f"{discard_cycles} complete cycle(s) (the first is start-up)")
    phase_time = np.arange(samples) * period / samples
    columns = {}
    spread = 0.0
    for name in ("cl", "cd", "cm"):
        values = getattr(history, name)
        per_cycle = np.array([np.interp(j * period + phase_time, history.time, values) for j in cycles])
        columns[name] = per_cycle.mean(axis=0)
        if name == "cl" and len(cycles) >= 2:
            spread = float(np.max(np.abs(per_cycle[-1] - per_cycle[-2])))
    record = TimeHistory(time=phase_time, alpha=motion.alpha(phase_time), cl=columns["cl"], cd=columns["cd"],
                         cm=columns["cm"], frequency_hz=1.0 / period, reduced_frequency=motion.reduced_frequency,
                         semichord=motion.semichord, airspeed=motion.airspeed, reynolds=history.reynolds,
                         periodic=True, source=history.source,
                         description=f"CFD {history.description}: cycles {cycles[0] + 1}..{cycles[-1] + 1} of "
                                     f"{complete}, phase-averaged")
    return record, spread


def cycle_changes(history: TimeHistory, motion: PitchingMotion, samples: int = 128) -> list[dict]:
    """Cycle-to-cycle change of c_l: for each complete cycle j >= 2 (1-based), the max and rms
    of c_l(cycle j) - c_l(cycle j - 1) at ``samples`` uniform phases.  Periodicity shows as
    changes that fall towards zero."""
    period = motion.period
    complete = int(math.floor(history.time[-1] / period + 0.005))
    phase_time = np.arange(samples) * period / samples
    cycles = [np.interp(j * period + phase_time, history.time, history.cl) for j in range(complete)]
    return [{"cycle": j + 1, "max_abs_cl_change": float(np.max(np.abs(cycles[j] - cycles[j - 1]))),
             "rms_cl_change": float(np.sqrt(np.mean((cycles[j] - cycles[j - 1]) ** 2))),
             "cl_max": float(cycles[j].max())} for j in range(1, complete)]


def write_record(record: TimeHistory, path, *, section: str, motion: PitchingMotion, source: str) -> Path:
    """``path`` (CSV ``phase_rad,alpha_deg,cl,cd,cm``, one periodic cycle) and its sidecar
    ``*.meta.json`` (:func:`gkflight.identification.data.write_record_metadata`), so that
    :func:`gkflight.identification.data.read_record` and ``gkflight identify-transient`` read it."""
    path = Path(path)
    phase = 2 * math.pi * record.time * record.frequency_hz
    rows = [f"{ph:.15g},{a:.12g},{cl:.8g},{cd:.8g},{cm:.8g}"
            for ph, a, cl, cd, cm in zip(phase, record.alpha_deg, record.cl, record.cd, record.cm)]
    path.write_text("phase_rad,alpha_deg,cl,cd,cm\n" + "\n".join(rows) + "\n")
    write_record_metadata(path, semichord_m=motion.semichord, airspeed_m_s=motion.airspeed, reynolds=record.reynolds,
                          section=section, motion=motion, source=source)
    return path


def write_history_csv(history: TimeHistory, path) -> Path:
    """The raw force history (every time step): ``time_s,alpha_deg,cl,cd,cm``."""
    path = Path(path)
    cm = history.cm if history.cm is not None else np.full(len(history), np.nan)
    rows = [f"{t:.10g},{a:.8g},{cl:.8g},{cd:.8g},{m:.8g}"
            for t, a, cl, cd, m in zip(history.time, history.alpha_deg, history.cl, history.cd, cm)]
    path.write_text("time_s,alpha_deg,cl,cd,cm\n" + "\n".join(rows) + "\n")
    return path


# ----------------------------------------------------------------------------------------
# mesh convergence
# ----------------------------------------------------------------------------------------
def mesh_convergence(root, templates, *, levels=("coarse", "medium", "fine"), alpha_deg: float = 8.0,
                     reduced_frequency: float = 0.35, cycles: float = 2.0, base: dict | None = None,
                     niceness: int = 0, progress=None, engine: OpenFoam | None = None) -> list[dict]:
    """One steady angle and one short transient at each mesh level (same first-cell height,
    refined along the surface, wake and normal); resumable case by case under ``root``.

    Returns per level: cells, steady c_l, c_d, c_m, and of the last transient cycle
    c_l,max, c_l,min, loop area, wall time per cycle."""
    from gkflight.dynamics.pitching import loop_area

    base = dict(base or {})
    rows = []
    for level in levels:
        steady = steady_run(alpha_deg, mesh=level, **base)
        result = run_case(steady, Path(root) / steady.name, templates, niceness=niceness, progress=progress,
                          engine=engine)
        coefficients = steady_coefficients(result.history)
        pitching = pitching_run(reduced_frequency, mesh=level, cycles=cycles, **base)
        transient = run_case(pitching, Path(root) / pitching.name, templates, niceness=niceness, progress=progress,
                             engine=engine)
        record, spread = cycle_record(transient.history, pitching.motion, discard_cycles=int(cycles) - 1)
        rows.append({"level": mesh_spec(level).name, "cells": steady.mesh.cells, "steady_alpha_deg": alpha_deg,
                     "steady_cl": coefficients.cl, "steady_cd": coefficients.cd, "steady_cm": coefficients.cm,
                     "steady_cl_std": coefficients.cl_std, "k": reduced_frequency,
                     "transient_cl_max": float(record.cl.max()), "transient_cl_min": float(record.cl.min()),
                     "transient_cm_min": float(record.cm.min()),
                     "transient_loop_area": loop_area(record.alpha, record.cl),
                     "steady_wall_time_s": result.wall_time_s,
                     "transient_wall_time_per_cycle_s": transient.wall_time_s / cycles,
                     "transient_steps_per_cycle": transient.time_steps / cycles,
                     "yplus": transient.yplus})
    return rows


# ----------------------------------------------------------------------------------------
# mesh files (ASCII polyMesh)
# ----------------------------------------------------------------------------------------
def _foam_list_body(text: str) -> str:
    """The text between the outer parentheses of an OpenFOAM list file (after FoamFile)."""
    body = text[text.index("}", text.index("FoamFile")) + 1:]
    return body[body.index("(") + 1: body.rindex(")")]


def read_patch_points(case_dir, patch: str = "aerofoil") -> np.ndarray:
    """Coordinates (M x 3, m) of the mesh points on ``patch`` (ASCII polyMesh)."""
    mesh = Path(case_dir) / "constant" / "polyMesh"
    boundary = (mesh / "boundary").read_text()
    match = re.search(rf"\b{re.escape(patch)}\s*\{{[^}}]*?nFaces\s+(\d+);[^}}]*?startFace\s+(\d+);", boundary, re.S)
    if not match:
        raise ValueError(f"{mesh / 'boundary'}: no patch {patch!r}")
    count, start = int(match.group(1)), int(match.group(2))
    points = np.array([[float(v) for v in line.strip("() \t").split()]
                       for line in _foam_list_body((mesh / "points").read_text()).split("\n") if "(" in line])
    faces = re.findall(r"\d+\(([\d ]+)\)", _foam_list_body((mesh / "faces").read_text()))
    ids = sorted({int(v) for face in faces[start:start + count] for v in face.split()})
    return points[ids]
