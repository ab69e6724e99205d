"""One variable table per source FMU (plate3dof.variables.Variable) and the profile it builds.

The FMU shells in fmu_src/ register exactly these variables and build their profile with
`SourceSpec.build(parameter values)`; the build, SSP connectors and docs read the same tables.
Vehicle parameters carry the plate's names (lx1..lx4, ly1..ly4; v and s0 are the sources' own)
so an SSP can bind one value to the plate and its source.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from ..params import parameter_meta
from ..variables import DEFAULT_PARAMS, SUPPORTS, Variable, check_value
from .base import Profile, Vehicle
from .harmonic import HarmonicTrack
from .heaviside import CASES, CUSTOM, HeavisideProfile, case_mask
from .measured import EXAMPLE_CSV, MeasuredTrack, example_csv_path
from .obstacles import ObstacleCourse
from .random_track import iso8608_road, rail_track
from .spectra import RAIL_SPECTRA

TIMING = ("Timing: after initialization the outputs are the values at the start time t0; after "
          "doStep(t, dt) they are the values at t + dt, so a Jacobi master hands the plate "
          "h(t_k), dh(t_k) for its step from t_k.")
GEOMETRY = ("Support j is at s0 + v t + X_j along the track, X = (lx1, -lx2, -lx3, lx4); "
            "supports 1, 2 run on the left track, 3, 4 on the right.")


def _par(name: str, unit: str, description: str, start, type: str = "Real") -> Variable:
    # fixed: the profile is built from the parameters at initialization
    return Variable(name, "parameter", unit, description, type=type, start=start, variability="fixed")


OUTPUT_VARIABLES: tuple[Variable, ...] = tuple(
    [Variable(f"h{j}", "output", "m", f"height under support {j} (positive up) at the last "
              f"communication point") for j in SUPPORTS]
    + [Variable(f"dh{j}", "output", "m/s", f"exact rate of h{j} (not a finite difference)")
       for j in SUPPORTS]
    # appended (the value references of h, dh stay): the rate's rate, which a wheelset holds
    # over the step as r + dr tau + ddr tau^2 / 2 (issue 27: the rail rule adds no error)
    + [Variable(f"ddh{j}", "output", "m/s2", f"exact second derivative of h{j} (0 where the "
                f"profile is piecewise linear; the right-hand value at a kink or edge)")
       for j in SUPPORTS])

VEHICLE_VARIABLES: tuple[Variable, ...] = tuple(
    [_par("v", "m/s", "vehicle speed along the track (forward: towards supports 1 and 4)", 5.0),
     _par("s0", "m", "track position of the geometric centre C at t = 0", 0.0)]
    + [_par(f"lx{j}", **parameter_meta(f"lx{j}"), start=getattr(DEFAULT_PARAMS, f"lx{j}")) for j in SUPPORTS]
    + [_par(f"ly{j}", **parameter_meta(f"ly{j}"), start=getattr(DEFAULT_PARAMS, f"ly{j}")) for j in SUPPORTS])


@dataclass(frozen=True)
class SourceSpec:
    name: str
    model_name: str             # the FMU's model name (and file name)
    description: str
    variables: tuple[Variable, ...]
    _build: Callable[[Mapping[str, Any], str | None], Profile]

    @property
    def parameters(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.causality == "parameter")

    def defaults(self) -> dict[str, Any]:
        return {v.name: v.start for v in self.parameters}

    def resolve(self, values: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The given parameter values (each checked by its type and rule) over the defaults; an
        unknown name is refused."""
        vals = self.defaults()
        unknown = set(values or {}) - set(vals)
        if unknown:
            from ..params import ParameterError
            name = sorted(unknown)[0]
            raise ParameterError(name, (values or {})[name], f"is not a parameter of the {self.name} "
                                 f"source (known: {', '.join(vals)})")
        table = {v.name: v for v in self.parameters}
        vals.update({k: check_value(table[k], v) for k, v in (values or {}).items()})
        return vals

    def build(self, values: Mapping[str, Any] | None = None, resources: str | None = None) -> Profile:
        """The profile of the given parameter values (defaults for the rest)."""
        return self._build(self.resolve(values), resources)


def _heaviside(v: Mapping[str, Any], _res) -> Profile:
    mask = case_mask(int(v["case"]), [v[f"mask{j}"] for j in SUPPORTS])
    return HeavisideProfile(mask, float(v["amplitude"]), float(v["t_step"]))


def _csv_path(file: str, resources: str | None) -> Path:
    if file:
        return Path(file)
    if resources:   # the copy shipped in this FMU's resources (this package's data, bundled
        # under the FMU's private package name: plate3dof.fmu_build.build)
        package = Path(__file__).resolve().parents[1].name
        for candidate in (Path(resources) / EXAMPLE_CSV, Path(resources) / package / "data" / EXAMPLE_CSV):
            if candidate.is_file():
                return candidate
    return example_csv_path()


HEAVISIDE = SourceSpec(
    "heaviside", "SourceHeaviside",
    "Heaviside excitation of the paper: h_j = amplitude mask_j H(t - t_step), dh = 0, H "
    "right-continuous (at t_step the output is already the stepped value). " + TIMING,
    (_par("case", "1", "excitation case: 0..5 = " + ", ".join(CASES) + f" (docs/model.md); {CUSTOM} = "
          "use mask1..mask4", 0, type="Integer"),
     *[_par(f"mask{j}", "1", f"share of the step under support {j} (used when case = {CUSTOM})", 1.0)
       for j in SUPPORTS],
     _par("amplitude", "m", "step height", 0.01),
     _par("t_step", "s", "time of the step", 0.0),
     *OUTPUT_VARIABLES),
    _heaviside)

OBSTACLES = SourceSpec(
    "obstacles", "SourceObstacles",
    "Travelling obstacles (wedge drop, step, ramp, cosine bump, pothole) met by each support at "
    "its own time. " + GEOMETRY + " " + TIMING,
    (*VEHICLE_VARIABLES,
     _par("obstacles", "", "obstacle list 'kind(x=.., height=.., length=.., side=left|right|both); "
          "...' with kind step(x, height), ramp/wedge/bump(x, height, length), pothole(x, depth, "
          "length); x along the track [m]", "wedge(x=1.0, height=0.03, length=0.5)", type="String"),
     *OUTPUT_VARIABLES),
    lambda v, _r: ObstacleCourse.parse(Vehicle.from_values(v), str(v["obstacles"])))

HARMONIC = SourceSpec(
    "harmonic", "SourceHarmonic",
    "Harmonic road/rail waviness z = amplitude sin(2 pi s / wavelength + phase) per track. "
    + GEOMETRY + " " + TIMING,
    (*VEHICLE_VARIABLES,
     *[_par(f"wavelength_{s}", "m", f"wavelength of the {s} track", 2.0) for s in ("left", "right")],
     *[_par(f"amplitude_{s}", "m", f"amplitude of the {s} track", 0.005) for s in ("left", "right")],
     *[_par(f"phase_{s}", "rad", f"phase of the {s} track at s = 0", 0.0) for s in ("left", "right")],
     *OUTPUT_VARIABLES),
    lambda v, _r: HarmonicTrack(Vehicle.from_values(v),
                                (float(v["wavelength_left"]), float(v["wavelength_right"])),
                                (float(v["amplitude_left"]), float(v["amplitude_right"])),
                                (float(v["phase_left"]), float(v["phase_right"]))))

ISO8608 = SourceSpec(
    "iso8608", "SourceISO8608",
    "Random road after ISO 8608 (classes A..H, Gd(n) = Gd(n0) (n/n0)^-w, n0 = 0.1 cycles/m) by "
    "harmonic superposition (exact h and dh), two tracks with coherence exp(-coherence_decay n B), "
    "B = (ly1+ly2+ly3+ly4)/2; reproducible from the seed. " + GEOMETRY + " " + TIMING,
    (*VEHICLE_VARIABLES,
     _par("road_class", "", "ISO 8608 class A..H (geometric-mean Gd(n0))", "C", type="String"),
     _par("waviness", "1", "waviness w of Gd(n) (ISO 8608: 2)", 2.0),
     _par("seed", "1", "random seed of the phases", 0, type="Integer"),
     _par("n_min", "1/m", "lowest spatial frequency synthesised [cycles/m]", 0.011),
     _par("n_max", "1/m", "highest spatial frequency synthesised [cycles/m]", 2.83),
     _par("n_harmonics", "1", "number of equally spaced harmonics (period 1/dn)", 2048, type="Integer"),
     _par("coherence_decay", "1", "left/right coherence exp(-coherence_decay n B)", 1.0),
     *OUTPUT_VARIABLES),
    lambda v, _r: iso8608_road(Vehicle.from_values(v), str(v["road_class"]), int(v["seed"]),
                               float(v["n_min"]), float(v["n_max"]), int(v["n_harmonics"]),
                               float(v["waviness"]), float(v["coherence_decay"])))

RAIL = SourceSpec(
    "rail", "SourceRail",
    "Railway vertical track irregularity with cross-level by harmonic superposition (exact h and "
    "dh): FRA classes 1..6 or German low/high disturbance; left rail = centreline + c/2, right = "
    "centreline - c/2. " + GEOMETRY + " " + TIMING,
    (*VEHICLE_VARIABLES,
     _par("spectrum", "", "one of " + ", ".join(RAIL_SPECTRA), "FRA4", type="String"),
     _par("seed", "1", "random seed of the phases", 0, type="Integer"),
     _par("n_min", "1/m", "lowest spatial frequency synthesised [cycles/m] (1/304.8 m)", 1 / 304.8),
     _par("n_max", "1/m", "highest spatial frequency synthesised [cycles/m] (1/1.524 m)", 1 / 1.524),
     _par("n_harmonics", "1", "number of equally spaced harmonics (period 1/dn)", 2048, type="Integer"),
     *OUTPUT_VARIABLES),
    lambda v, _r: rail_track(Vehicle.from_values(v), str(v["spectrum"]), int(v["seed"]),
                             float(v["n_min"]), float(v["n_max"]), int(v["n_harmonics"])))

CSV = SourceSpec(
    "csv", "SourceCSV",
    "Measured two-track profile from a CSV table distance,left,right [m], PCHIP-interpolated (C1: "
    "exact dh), held at the end values beyond the table. " + GEOMETRY + " " + TIMING,
    (*VEHICLE_VARIABLES,
     _par("file", "", f"CSV path; empty: the table shipped in the FMU resources ({EXAMPLE_CSV}, "
          "a synthetic stand-in, not a measurement)", "", type="String"),
     *OUTPUT_VARIABLES),
    lambda v, res: MeasuredTrack.from_csv(Vehicle.from_values(v), _csv_path(str(v["file"]), res)))

SOURCES: dict[str, SourceSpec] = {s.name: s for s in (HEAVISIDE, OBSTACLES, HARMONIC, ISO8608, RAIL, CSV)}

HEAVISIDE_VARIABLES = HEAVISIDE.variables
OBSTACLES_VARIABLES = OBSTACLES.variables
HARMONIC_VARIABLES = HARMONIC.variables
ISO8608_VARIABLES = ISO8608.variables
RAIL_VARIABLES = RAIL.variables
CSV_VARIABLES = CSV.variables
