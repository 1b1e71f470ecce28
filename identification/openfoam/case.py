"""One 2-D case (:class:`CfdRun`: section, flow, motion, mesh, solver settings) and its writer
(:func:`write_case`: the OpenFOAM dictionaries from the templates of ``cases/cfd/templates``).

Physics: incompressible k-omega SST with wall functions, or Langtry-Menter transition on a
wall-resolved mesh (:data:`TRANSITION_SETUP`), free-stream far field; steady angles with simpleFoam
or as URANS in time (pimpleFoam, gated by the steady-points module), pitching with pimpleFoam and a
solid-body rotation of the whole mesh about the quarter chord,
alpha(t) = alpha_mean + amplitude sin(omega t) (:class:`PitchingMotion`).
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path

from gkflight.dynamics.pitching import PitchingMotion
from gkflight.identification.openfoam.mesh import (DEFAULT_WALL_FUNCTION, MESH_LEVELS, SPAN_CHORDS, MeshSpec,
                                                   WallFunction, block_mesh_dict, mesh_first_cell_height, mesh_spec,
                                                   wall_function, with_farfield, yplus_estimate)
from gkflight.identification.section_geometry import CoordinateSection, Naca4, is_coordinate_file, section_geometry

__all__ = ["KINEMATIC_VISCOSITY_AIR", "REYNOLDS_RANGE", "CASE_SPEC", "TURBULENCE_MODELS", "TRANSITION_MODELS",
           "TURBULENCE_INTENSITY_RANGE", "C_MU", "transition_onset_momentum_thickness_reynolds", "CfdRun",
           "STEADY_SOLVERS", "PRESSURE_TOLERANCES", "MESH_MOTIONS", "TRANSITION_SETUP", "TRANSITION_PITCHING_COURANT",
           "transition_pitching_run", "PITCHING_ONLY_FIELDS", "URANS_STEADY_FIELDS",
           "pitching_run", "steady_run", "steady_urans_run", "FIELD_FILES", "TRANSITION_FIELDS", "write_case"]

KINEMATIC_VISCOSITY_AIR = 1.5e-5  # m^2/s
REYNOLDS_RANGE = (5e4, 5e6)
CASE_SPEC = "case.json"
#: RANS models: k-omega SST (fully turbulent) and Langtry-Menter's transition model on top of it
#: (gammaInt, ReThetat; needs a wall-resolved mesh, the "low_re" wall treatment).
TURBULENCE_MODELS = ("kOmegaSST", "kOmegaSSTLM")
TRANSITION_MODELS = ("kOmegaSSTLM",)
#: Free-stream turbulence intensity Tu = sqrt(2 k / 3) / U (fraction): 0.01 % .. 10 %.
TURBULENCE_INTENSITY_RANGE = (1e-4, 0.1)
C_MU = 0.09  # k-omega: omega = sqrt(k) / (C_mu^0.25 L)
#: Solvers of a steady angle: simpleFoam (steady RANS iterations) or pimpleFoam (URANS in time,
#: averaged behind the gate of results.steady_gate; the transition model diverges in simpleFoam).
STEADY_SOLVERS = ("simpleFoam", "pimpleFoam")
#: GAMG tolerances (tolerance, relTol) of p and pFinal in PIMPLE.  "tight": the pitching study's;
#: "loose": the transition trials' (pFinal 1e-7 / relTol 0 took 160-230 GAMG sweeps a step, five
#: times the cost, for continuity errors already 1e-8).
PRESSURE_TOLERANCES = {"tight": {"p": (1e-7, 0.01), "pFinal": (1e-7, 0.0)},
                       "loose": {"p": (1e-6, 0.05), "pFinal": (1e-6, 0.02)}}
#: How a pitching section moves its mesh: "solid_body", the whole mesh rotates (the far field
#: too, at the pitch rate times its distance: at 80 c and k = 1.40 the far field sweeps at 39
#: times U and the forces go wrong from the first half cycle, docs/cfd.md); "morphing", the
#: aerofoil rotates, the far field stays fixed and the cells between follow a displacement
#: Laplacian (diffusivity quadratic in the inverse distance to the aerofoil: rigid near the wall).
MESH_MOTIONS = ("solid_body", "morphing")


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
    wall cells at the leading edge, where a Co-5 limit alone would set the step by those few cells.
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
    #: a key of TURBULENCE_MODELS; "kOmegaSSTLM" (transition) needs wall_function="low_re" and a mesh
    #: sized for y+ <= 1 (resolved_wall_mesh)
    turbulence_model: str = "kOmegaSST"
    #: free-stream turbulence length scale (chords): omega = sqrt(k) / (C_mu^0.25 L); None: from
    #: viscosity_ratio, omega = k / (viscosity_ratio nu)
    turbulence_length_scale_c: float | None = None
    #: solver of a steady angle (STEADY_SOLVERS); "pimpleFoam" runs ``convective_times`` c / U of
    #: URANS from uniform flow, gated over windows of ``averaging_window_convective`` c / U
    steady_solver: str = "simpleFoam"
    convective_times: float = 30.0
    averaging_window_convective: float = 5.0
    #: a key of PRESSURE_TOLERANCES (PIMPLE runs)
    pressure_tolerance: str = "tight"
    #: a key of MESH_MOTIONS (pitching runs)
    mesh_motion: str = "solid_body"
    #: k-omega SST decay control (Spalart and Rumsey 2007): sustaining terms keep the far-field k
    #: and omega in the free stream, so the turbulence intensity at the section is the given one
    #: whatever the far-field distance (without them it decays on the way: 0.2 % at the far field
    #: gives 0.19, 0.17 and 0.15 % at the leading edge with the far field at 16, 40 and 80 c)
    sustain_freestream_turbulence: bool = False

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
        self._check_turbulence(law)
        self._check_solver()
        for key, (lo, hi) in (("yplus_calibration", (0.1, 10.0)), ("yplus_exponent", (0.3, 1.5))):
            value = getattr(self.mesh, key)
            if value is not None and not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"MeshSpec.{key} must be in {lo:g}..{hi:g}, got {value!r}")
        yplus = self.yplus_estimate
        lo, hi = law.yplus_range
        if self.check_wall_yplus and not lo <= yplus <= hi:
            what = ("the resolved wall (no wall function)" if law.resolved else "the wall functions")
            raise ValueError(f"mesh {self.mesh.name!r}: first-cell y+ estimate {yplus:.3g} (calibrated mean wall y+ of "
                             f"the {law.name!r} wall function, {law.coefficient:g} (flat-plate y+)^{law.exponent:g}; "
                             f"Re {self.reynolds:g}, "
                             f"first cell {self.first_cell_height / self.chord:.3g} chord) is outside {lo:g}..{hi:g}, "
                             f"the range of {what}; change MeshSpec.wall_yplus or first_cell_height_c")

    def _check_turbulence(self, law: WallFunction) -> None:
        if self.turbulence_model not in TURBULENCE_MODELS:
            raise ValueError(f"CfdRun.turbulence_model must be one of {', '.join(TURBULENCE_MODELS)}, "
                             f"got {self.turbulence_model!r}")
        if self.turbulence_model in TRANSITION_MODELS and not law.resolved:
            raise ValueError(f"CfdRun.turbulence_model {self.turbulence_model!r} is a transition model: it needs a "
                             f"wall-resolved mesh (wall_function='low_re', first cell at y+ <= 1: resolved_wall_mesh), "
                             f"not the {law.name!r} wall function")
        low, high = TURBULENCE_INTENSITY_RANGE
        if not low <= self.turbulence_intensity <= high:
            raise ValueError(f"CfdRun.turbulence_intensity must be in {low:g}..{high:g} (0.01..10 %), got "
                             f"{self.turbulence_intensity!r}")
        length = self.turbulence_length_scale_c
        if length is not None and not (math.isfinite(length) and length > 0):
            raise ValueError(f"CfdRun.turbulence_length_scale_c must be finite and > 0 (chords) or None, got {length!r}")

    def _check_solver(self) -> None:
        if self.steady_solver not in STEADY_SOLVERS:
            raise ValueError(f"CfdRun.steady_solver must be one of {', '.join(STEADY_SOLVERS)}, got {self.steady_solver!r}")
        if self.mesh_motion not in MESH_MOTIONS:
            raise ValueError(f"CfdRun.mesh_motion must be one of {', '.join(MESH_MOTIONS)}, got {self.mesh_motion!r}")
        if self.pressure_tolerance not in PRESSURE_TOLERANCES:
            raise ValueError(f"CfdRun.pressure_tolerance must be one of {', '.join(PRESSURE_TOLERANCES)}, got "
                             f"{self.pressure_tolerance!r}")
        window = self.averaging_window_convective
        if not (math.isfinite(window) and window >= 1.0):
            raise ValueError(f"CfdRun.averaging_window_convective must be >= 1 convective time (c / U): the gate "
                             f"averages c_l over windows of that many c / U; got {window!r}")
        if not (math.isfinite(self.convective_times) and self.convective_times >= 2 * window):
            raise ValueError(f"CfdRun.convective_times must be >= two averaging windows (2 x {window:g} c / U), got "
                             f"{self.convective_times!r}")

    @property
    def urans_steady(self) -> bool:
        """A steady angle solved as URANS (pimpleFoam) behind the convergence gate."""
        return self.motion is None and self.steady_solver == "pimpleFoam"

    @property
    def application(self) -> str:
        return "simpleFoam" if self.steady and not self.urans_steady else "pimpleFoam"

    @property
    def convective_time(self) -> float:
        """c / U (s)."""
        return self.chord / self.airspeed

    @property
    def max_time_step(self) -> float:
        """Largest pimpleFoam step (s): min(T / min_steps_per_cycle, max_step_convective c / U); 1 for simpleFoam."""
        if self.application == "simpleFoam":
            return 1.0
        step = self.max_step_convective * self.convective_time
        return step if self.steady else min(self.motion.period / self.min_steps_per_cycle, step)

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
        if self.urans_steady:
            return self.convective_times * self.convective_time
        return float(self.steady_iterations) if self.steady else self.cycles * self.motion.period

    @property
    def name(self) -> str:
        if self.steady:
            return (f"steady_alpha{self.alpha_deg:+06.2f}_{self.mesh.name}{'_urans' if self.urans_steady else ''}"
                    f"{'_sustained' if self.sustain_freestream_turbulence else ''}")
        m = self.motion
        return (f"pitch_{m.alpha_mean_deg:g}pm{m.alpha_amplitude_deg:g}_k{m.reduced_frequency:.4f}_"
                f"{self.mesh.name}{'_sustained' if self.sustain_freestream_turbulence else ''}"
                f"{'_morphing' if self.mesh_motion == 'morphing' else ''}")

    def to_dict(self) -> dict:
        """The run's fields that matter for its kind (a steady run has no cycles or time step)."""
        data = asdict(self)
        data.pop("check_wall_yplus")  # a validation switch, not the case
        for key, default in (("turbulence_model", "kOmegaSST"), ("turbulence_length_scale_c", None),
                             ("pressure_tolerance", "tight"), ("sustain_freestream_turbulence", False),
                             ("mesh_motion", "solid_body")):
            if data[key] == default:  # a case written before these options is the same case
                data.pop(key)
        if self.urans_steady:
            unused = ("cycles", "min_steps_per_cycle", "steady_iterations", "mesh_motion")
        else:
            unused = (PITCHING_ONLY_FIELDS if self.steady else ("steady_iterations",)) + URANS_STEADY_FIELDS
        for key in unused:
            data.pop(key, None)     # None: a default already dropped above
        data["airspeed_m_s"] = self.airspeed
        if isinstance(self.geometry, CoordinateSection):  # the file's content, not only its name
            data["section_sha256"] = self.geometry.sha256
        return data


PITCHING_ONLY_FIELDS = ("cycles", "max_courant", "min_steps_per_cycle", "outer_correctors", "max_step_convective",
                        "mesh_motion")
#: Fields of a steady angle run as URANS only (dropped from the other runs' case.json).
URANS_STEADY_FIELDS = ("steady_solver", "convective_times", "averaging_window_convective")
#: The wall-resolved transition set-up of the steady URANS points: Langtry-Menter on the "resolved"
#: mesh (trial t06b of cases/cfd/transition_trials) with its far field at 80 c (the far-field study
#: of docs/cfd.md: 16 c lost 13 % of c_l at 8 deg), Tu 0.2 % and L = 0.04 c (0.01 m at c = 0.25 m) at
#: the far field, pimpleFoam at Co <= 20 and dt <= 0.03 c / U, the loose pressure tolerances.
TRANSITION_SETUP = {"mesh": with_farfield("resolved", 80.0), "wall_function": "low_re", "turbulence_model": "kOmegaSSTLM",
                    "turbulence_intensity": 0.002, "turbulence_length_scale_c": 0.04, "steady_solver": "pimpleFoam",
                    "pressure_tolerance": "loose", "max_step_convective": 0.03, "max_courant": 20.0,
                    "outer_correctors": 3, "mesh_motion": "morphing"}


#: Courant limit of the transition set-up's pitching runs.  At its steady points' Co 20 a pitching
#: run blows up near the leading edge from the second cycle on, on each downstroke at alpha 16-17
#: deg, and Co 10 later in the same downstroke; Co 5 passes it, and its c_l is near Co 10's where
#: both run clean while Co 20's is not (docs/cfd.md, "The time step of a pitching run").
TRANSITION_PITCHING_COURANT = 5.0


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


def transition_pitching_run(reduced_frequency: float, **options) -> CfdRun:
    """A pitching case on the transition set-up (:data:`TRANSITION_SETUP`, at Co <=
    :data:`TRANSITION_PITCHING_COURANT`); ``options`` override it."""
    setup = {key: value for key, value in TRANSITION_SETUP.items() if key != "steady_solver"}
    return pitching_run(reduced_frequency, **{**setup, "max_courant": TRANSITION_PITCHING_COURANT, **options})


def steady_run(alpha_deg: float, **options) -> CfdRun:
    return CfdRun(alpha_deg=alpha_deg, **options)


def steady_urans_run(alpha_deg: float, **options) -> CfdRun:
    """A steady angle as URANS on the transition set-up (:data:`TRANSITION_SETUP`); ``options`` override it."""
    return CfdRun(alpha_deg=alpha_deg, **{**TRANSITION_SETUP, **options})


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
               "nut": "volScalarField", "gammaInt": "volScalarField", "ReThetat": "volScalarField",
               "pointDisplacement": "pointVectorField"}
#: fvSolution's solver of the morphing mesh's displacement Laplacian
MORPHING_SOLVER = """
    cellDisplacement
    {
        solver          GAMG;
        smoother        GaussSeidel;
        tolerance       1e-6;
        relTol          0;
    }"""
#: Transport equations of the transition model, besides k and omega.
TRANSITION_FIELDS = ("gammaInt", "ReThetat")


def transition_onset_momentum_thickness_reynolds(turbulence_intensity: float) -> float:
    """Free-stream Re_theta,t of Langtry and Menter (2009, zero pressure gradient), Tu in %:
    1173.51 - 589.428 Tu + 0.2196 / Tu^2 (Tu <= 1.3 %), 331.5 (Tu - 0.5658)^-0.671 above."""
    tu = 100.0 * turbulence_intensity
    return 1173.51 - 589.428 * tu + 0.2196 / tu ** 2 if tu <= 1.3 else 331.5 * (tu - 0.5658) ** -0.671


def _turbulence_values(run: CfdRun, k: float) -> dict:
    """Template values of the turbulence model: the model, its fields, omega and Re_theta,t."""
    transition = run.turbulence_model in TRANSITION_MODELS
    fields = "|".join(("k", "omega") + (TRANSITION_FIELDS if transition else ()))
    bounded = "bounded " if run.application == "simpleFoam" else ""
    schemes = "".join(f"\n    div(phi,{name}) {bounded}Gauss limitedLinear 1;" for name in TRANSITION_FIELDS)
    if run.turbulence_length_scale_c is None:
        omega = k / (run.viscosity_ratio * run.kinematic_viscosity)
    else:
        omega = math.sqrt(k) / (C_MU ** 0.25 * run.turbulence_length_scale_c * run.chord)
    coefficients = (f"\n    {run.turbulence_model}Coeffs\n    {{\n        decayControl    yes;\n        kInf            {k:.8g};\n"
                    f"        omegaInf        {omega:.8g};\n    }}" if run.sustain_freestream_turbulence else "")
    return {"turbulence_model": run.turbulence_model, "turbulence_fields": fields,
            "turbulence_coefficients": coefficients,
            "transition_schemes": schemes if transition else "", "omega": f"{omega:.8g}",
            "re_theta_t": f"{transition_onset_momentum_thickness_reynolds(run.turbulence_intensity):.8g}"}


def _pressure_values(run: CfdRun) -> dict:
    tolerances = PRESSURE_TOLERANCES[run.pressure_tolerance]
    return {"p_tolerance": f"{tolerances['p'][0]:g}", "p_rel_tol": f"{tolerances['p'][1]:g}",
            "p_final_tolerance": f"{tolerances['pFinal'][0]:g}", "p_final_rel_tol": f"{tolerances['pFinal'][1]:g}"}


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
        "nu": f"{run.kinematic_viscosity:.8g}",
        "pitch_axis": _vector((0.25 * run.chord, 0.0, 0.0)),
        "lift_dir": _vector((-math.sin(alpha), math.cos(alpha), 0.0)), "drag_dir": _vector(wind),
        "airspeed": f"{U:.10g}", "chord": f"{run.chord:.10g}",
        "reference_area": f"{run.chord * SPAN_CHORDS * run.chord:.10g}",
        "subdomains": processes, "outer_correctors": run.outer_correctors, "nut_wall_function": run.wall.nut,
        "ddt": "steadyState" if run.application == "simpleFoam" else "Euler",
        "bounded": "bounded " if run.application == "simpleFoam" else "",
        **_turbulence_values(run, k), **_pressure_values(run),
        "mesh_motion_solver": MORPHING_SOLVER if motion is not None and run.mesh_motion == "morphing" else "",
    }
    if run.urans_steady:
        step, window = run.max_time_step, run.averaging_window_convective * run.convective_time
        values.update(application="pimpleFoam", end_time=f"{run.end_time:.10g}", delta_t=f"{step / 20:.6g}",
                      write_control="adjustableRunTime", write_interval=f"{window:.10g}", adjust_time_step="yes",
                      max_courant=f"{run.max_courant:g}", max_delta_t=f"{step:.6g}")
    elif run.steady:
        values.update(application="simpleFoam", end_time=run.steady_iterations, delta_t=1,
                      write_control="timeStep", write_interval=max(run.steady_iterations // 4, 1),
                      adjust_time_step="no", max_courant=1, max_delta_t=1)
    else:
        max_step = run.max_time_step
        values.update(application="pimpleFoam", end_time=f"{run.end_time:.10g}", delta_t=f"{max_step / 20:.6g}",
                      write_control="adjustableRunTime", write_interval=f"{period / 4:.10g}",
                      adjust_time_step="yes", max_courant=f"{run.max_courant:g}", max_delta_t=f"{max_step:.6g}",
                      minus_amplitude_deg=f"{-motion.alpha_amplitude_deg:.10g}",
                      minus_amplitude_rad=f"{-math.radians(motion.alpha_amplitude_deg):.17g}",
                      omega_rad_s=f"{motion.angular_frequency:.10g}")
    files = {"0/U": "U", "0/p": "p", "0/k": "k", "0/omega": "omega", "0/nut": "nut",
             "constant/transportProperties": "transportProperties",
             "constant/turbulenceProperties": "turbulenceProperties", "system/fvSchemes": "fvSchemes",
             "system/fvSolution": "fvSolution.simple" if run.application == "simpleFoam" else "fvSolution.pimple",
             "system/controlDict": "controlDict", "system/decomposeParDict": "decomposeParDict"}
    if not run.steady and run.mesh_motion == "morphing":
        files.update({"constant/dynamicMeshDict": "dynamicMeshDict.morphing", "0/pointDisplacement": "pointDisplacement"})
    elif not run.steady:
        files["constant/dynamicMeshDict"] = "dynamicMeshDict"
    if run.wall.resolved:  # no wall function: k = 0 on the wall
        files["0/k"] = "k.lowRe"
    if run.turbulence_model in TRANSITION_MODELS:
        files.update({f"0/{name}": name for name in TRANSITION_FIELDS})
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

