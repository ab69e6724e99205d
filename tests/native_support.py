"""The native C core (fmu_src/native/plate_model.c) as a shared library for tests, via ctypes.

`native_core()` compiles plate_model.c with a freshly generated config.h (from the variable
table) and a small test shim into a temporary folder, once per test session, with the C
compiler of the `ziglang` package (falling back to the system gcc/cc with a clear message).
The shim only adds sizeof/offsetof checks of the struct layout and a C loop that drives
plate_post_jump/plate_outputs/plate_step exactly as plate3dof.simulate_exact drives the
library's stepper, so a 2000-step run costs one ctypes call.
"""
from __future__ import annotations

import atexit
import ctypes as C
import functools
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Sequence

import math

import numpy as np

from plate3dof.fmu_build.native_config import config_header
from plate3dof.model import PlateModel
from plate3dof.outputs import OUTPUT_NAMES, OutputMap
from plate3dof.params import PARAMETER_NAMES, PlateParams
from plate3dof.paths import native_dir

NATIVE_DIR = native_dir()   # plate3dof.paths: the one home of fmu_src
N_PAR, N_OUT = len(PARAMETER_NAMES), len(OUTPUT_NAMES)
MSG_LEN = 512
_D = C.c_double

_SHIM = r"""
#include <stddef.h>
#include "plate_model.h"
size_t shim_sizeof_model(void) { return sizeof(PlateModel); }
size_t shim_sizeof_disc(void) { return sizeof(PlateDiscretisation); }
size_t shim_offset(int i) {
    static const size_t off[] = {offsetof(PlateModel, xA), offsetof(PlateModel, G),
        offsetof(PlateModel, Minv), offsetof(PlateModel, A), offsetof(PlateModel, q_s),
        offsetof(PlateModel, C), offsetof(PlateModel, y0), offsetof(PlateDiscretisation, Gamma1)};
    return off[i];
}
/* simulate_exact: outputs at each communication point just after the inputs were applied.
 * Returns the number of points computed (fewer if an output or a step refused: not finite). */
int shim_run(const PlateModel *m, const PlateDiscretisation *d, int n, const double *h,
             const double *dh, double s[6], double h_end[4], double *y) {
    for (int k = 0; k < n; k++) {
        double sp[6];
        plate_post_jump(m, s, h_end, h + 4 * k, sp);
        if (plate_outputs(m, sp, h + 4 * k, dh + 4 * k, y + (size_t)N_OUT * k)) return k;
        if (k < n - 1 && plate_step(m, d, s, h_end, h + 4 * k, dh + 4 * k)) return k + 1;
    }
    return n;
}
"""


class PlateModelC(C.Structure):
    _fields_ = [("p", _D * N_PAR), ("xA", _D), ("yA", _D), ("x", _D * 4), ("y", _D * 4),
                ("G", (_D * 4) * 3), ("M", (_D * 3) * 3), ("Minv", (_D * 3) * 3),
                ("K", (_D * 3) * 3), ("B", (_D * 3) * 3), ("A", (_D * 6) * 6),
                ("Bh", (_D * 4) * 6), ("Br", (_D * 4) * 6), ("q_s", _D * 3), ("Q0", _D * 4),
                ("C", (_D * 6) * N_OUT), ("Dh", (_D * 4) * N_OUT), ("Dr", (_D * 4) * N_OUT),
                ("y0", _D * N_OUT), ("gA", _D * 3), ("unload_gain", _D * 4)]


class DiscretisationC(C.Structure):
    _fields_ = [("dt", _D), ("Phi", (_D * 6) * 6), ("Gamma0", (_D * 3) * 6),
                ("Gamma1", (_D * 3) * 6)]


def _arr(x) -> np.ndarray:
    return np.ctypeslib.as_array(x).copy()


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(C.POINTER(_D))


def compiler() -> list[str]:
    """The project's compiler for this machine, as the FMUs are built for it (plate3dof.fmu_build.
    toolchain.runtime_compiler), saying so when it is the system's because the ziglang package
    is missing."""
    from plate3dof.fmu_build.toolchain import have_zig, host_platform, runtime_compiler

    cmd = runtime_compiler(host_platform())
    if not have_zig():
        print(f"native_support: the ziglang package is not installed; using the system {cmd[0]}",
              file=sys.stderr)
    return cmd


def build_library(out: Path) -> Path:
    """Compile plate_model.c + the shim with a config.h generated now into out/; returns the .so."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.h").write_text(config_header())
    (out / "shim.c").write_text(_SHIM)
    lib = out / "libplate_core.so"
    cmd = [*compiler(), "-std=c11", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC",
           f"-I{out}", f"-I{NATIVE_DIR}", str(NATIVE_DIR / "plate_model.c"),
           str(NATIVE_DIR / "linalg.c"), str(NATIVE_DIR / "pyrepr.c"), str(out / "shim.c"),
           "-o", str(lib), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=out)   # runtime_compiler
    if r.returncode:
        raise RuntimeError(f"compiling the native core failed:\n{' '.join(cmd)}\n{r.stderr}")
    return lib


class NativeModel:
    """One PlateModel struct built by plate_model_build, its fields as numpy arrays."""

    def __init__(self, core: "NativeCore", st: PlateModelC):
        self.core, self.st = core, st
        for name, _ in PlateModelC._fields_:
            v = getattr(st, name)
            setattr(self, name, v if isinstance(v, float) else _arr(v))
        self._disc: dict[float, DiscretisationC] = {}

    def discretisation(self, dt: float) -> DiscretisationC:
        d = self._disc.get(dt)
        if d is None:
            d = DiscretisationC()
            status = self.core.lib.plate_discretise(C.byref(self.st), _D(dt), C.byref(d))
            if status:
                raise ArithmeticError(f"plate_discretise(dt = {dt!r}) returned {status}")
            self._disc[dt] = d
        return d

    def phi_gammas(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.discretisation(dt)
        return _arr(d.Phi), _arr(d.Gamma0), _arr(d.Gamma1)

    def outputs(self, s, h, dh) -> np.ndarray:
        y = np.empty(N_OUT)
        s, h, dh = (np.ascontiguousarray(v, float) for v in (s, h, dh))
        self.core.lib.plate_outputs(C.byref(self.st), _ptr(s), _ptr(h), _ptr(dh), _ptr(y))
        return y

    def derivatives(self, s, h, dh) -> np.ndarray:
        sd = np.empty(6)
        s, h, dh = (np.ascontiguousarray(v, float) for v in (s, h, dh))
        self.core.lib.plate_derivatives(C.byref(self.st), _ptr(s), _ptr(h), _ptr(dh), _ptr(sd))
        return sd

    def equilibrium(self, h) -> np.ndarray:
        s = np.empty(6)
        h = np.ascontiguousarray(h, float)
        self.core.lib.plate_equilibrium(C.byref(self.st), _ptr(h), _ptr(s))
        return s

    def liftoff(self, y) -> bool:
        return bool(self.core.lib.plate_liftoff(_ptr(np.ascontiguousarray(y, float))))

    def run(self, h: np.ndarray, dh: np.ndarray, dt: float, s0=None, h_end0=None) -> np.ndarray:
        """Outputs (n, N_OUT) at the n communication points, as plate3dof.simulate_exact."""
        h = np.ascontiguousarray(h, float)
        dh = np.ascontiguousarray(dh, float)
        s = np.zeros(6) if s0 is None else np.array(s0, float)
        h_end = np.zeros(4) if h_end0 is None else np.array(h_end0, float)
        y = np.empty((len(h), N_OUT))
        n = self.core.lib.shim_run(C.byref(self.st), C.byref(self.discretisation(dt)), len(h),
                                   _ptr(h), _ptr(dh), _ptr(s), _ptr(h_end), _ptr(y))
        if n < len(h):
            raise ArithmeticError(f"point {n}: an output or the next state would not be finite")
        return y


class NativeCore:
    """ctypes view of the compiled core."""

    def __init__(self, lib_path: Path):
        self.lib = lib = C.CDLL(str(lib_path))
        P = C.POINTER(_D)
        lib.plate_validate.argtypes = [P, _D, _D, C.c_char_p, C.c_size_t]
        lib.plate_model_build.argtypes = [C.POINTER(PlateModelC), P, _D, _D, C.c_char_p, C.c_size_t]
        lib.plate_discretise.argtypes = [C.POINTER(PlateModelC), _D, C.POINTER(DiscretisationC)]
        for f in ("plate_outputs", "plate_derivatives"):
            getattr(lib, f).argtypes = [C.POINTER(PlateModelC), P, P, P, P]
        lib.plate_derivatives.restype = None
        lib.plate_equilibrium.argtypes = [C.POINTER(PlateModelC), P, P]
        lib.plate_liftoff.argtypes = [P]
        lib.shim_run.argtypes = [C.POINTER(PlateModelC), C.POINTER(DiscretisationC), C.c_int,
                                 P, P, P, P, P]
        lib.plate_equilibrium.restype = None
        for f in ("shim_sizeof_model", "shim_sizeof_disc", "shim_offset"):
            getattr(lib, f).restype = C.c_size_t
        lib.shim_offset.argtypes = [C.c_int]
        # the ctypes mirror must match the C layout field for field
        assert lib.shim_sizeof_model() == C.sizeof(PlateModelC)
        assert lib.shim_sizeof_disc() == C.sizeof(DiscretisationC)
        offs = [PlateModelC.xA.offset, PlateModelC.G.offset, PlateModelC.Minv.offset,
                PlateModelC.A.offset, PlateModelC.q_s.offset, PlateModelC.C.offset,
                PlateModelC.y0.offset, DiscretisationC.Gamma1.offset]
        assert [lib.shim_offset(i) for i in range(len(offs))] == offs

    @staticmethod
    def vector(params: PlateParams | Sequence[float]) -> np.ndarray:
        if isinstance(params, PlateParams):
            return np.array([getattr(params, n) for n in PARAMETER_NAMES], float)
        v = np.array(params, float)
        assert v.shape == (N_PAR,)
        return v

    def validate(self, params: PlateParams | Sequence[float], xA: float = 0.0,
                 yA: float = 0.0) -> tuple[int, str]:
        buf = C.create_string_buffer(MSG_LEN)
        code = self.lib.plate_validate(_ptr(self.vector(params)), xA, yA, buf, MSG_LEN)
        return code, buf.value.decode()

    def build(self, params: PlateParams | Sequence[float], xA: float = 0.0,
              yA: float = 0.0) -> NativeModel:
        """ValueError: a rule broken; ArithmeticError: valid but not finite in doubles."""
        st = PlateModelC()
        buf = C.create_string_buffer(MSG_LEN)
        code = self.lib.plate_model_build(C.byref(st), _ptr(self.vector(params)), xA, yA, buf,
                                          MSG_LEN)
        if code:
            raise (ValueError if code == 1 else ArithmeticError)(buf.value.decode())
        return NativeModel(self, st)


@functools.lru_cache(maxsize=None)
def native_core() -> NativeCore:
    """The core compiled once per test session (temporary folder removed at exit)."""
    out = Path(tempfile.mkdtemp(prefix="plate3dof_core_"))
    atexit.register(shutil.rmtree, out, ignore_errors=True)
    return NativeCore(build_library(out))


# --- a long-double reference: 11 more bits than the double results it judges -----------------
LD = np.longdouble
EXTENDED = bool(np.finfo(LD).eps <= 1.1e-19)   # x86's 80-bit long double; plain double elsewhere


def expm_long_double(Z: np.ndarray) -> np.ndarray:
    """Taylor series of 2^-s Z to 40 terms, squared s times, in long double: no Pade, no LU,
    nothing shared with the C code or scipy. s brings ||(2^-s Z)^8||^(1/8) below 1/8: the
    plate's Z is far from normal (||Z||_1 ~ k/m dt, its powers shrink like sqrt(k/m) dt), and
    scaling by ||Z||_1 would square 2^6 times more, losing the extra bits in the squarings."""
    Z = np.asarray(Z, LD)
    d8 = float(np.abs(np.linalg.matrix_power(Z, 8)).sum(axis=0).max()) ** 0.125
    s = max(0, math.ceil(math.log2(d8 * 8))) if d8 > 0 else 0
    A = Z / LD(2) ** s
    E = T = np.eye(len(Z), dtype=LD)
    for k in range(1, 40):
        T = T @ A / k
        E = E + T
    for _ in range(s):
        E = E @ E
    return E


def exact_long_double(p: PlateParams, h: np.ndarray, dh: np.ndarray, dt: float,
                      xA: float = 0.0, yA: float = 0.0) -> np.ndarray:
    """simulate_exact's outputs with the model, the exponential and the stepping in long double
    (M^-1 by cofactors); only the final output map is the library's, in double."""
    x, y = np.array(p.x, LD), np.array(p.y, LD)
    k, b = np.array(p.k, LD), np.array(p.b, LD)
    G = np.vstack([np.ones(4, LD), -y, x])
    K = sum(k[j] * np.outer(G[:, j], G[:, j]) for j in range(4))
    B = sum(b[j] * np.outer(G[:, j], G[:, j]) for j in range(4))
    Jx, Jy, Dxy = LD(p.Jx), LD(p.Jy), LD(p.Dxy)
    det = Jx * Jy - Dxy * Dxy
    Minv = np.array([[1 / LD(p.m), 0, 0], [0, Jy / det, Dxy / det], [0, Dxy / det, Jx / det]], LD)
    Z = np.zeros((12, 12), LD)
    Z[:3, 3:6] = np.eye(3)
    Z[3:6, :3], Z[3:6, 3:6], Z[3:6, 6:9], Z[6:9, 9:12] = -Minv @ K, -Minv @ B, Minv, np.eye(3)
    E = expm_long_double(Z * LD(dt))
    Phi, G0, G1 = E[:6, :6], E[:6, 6:9], E[:6, 9:12]
    Gk, Gb = G * k, G * b
    s, h_end = np.zeros(6, LD), np.zeros(4, LD)
    states = np.empty((len(h), 6), LD)
    for i in range(len(h)):
        hk, dhk = np.asarray(h[i], LD), np.asarray(dh[i], LD)
        s = s + np.concatenate([np.zeros(3, LD), Minv @ (Gb @ (hk - h_end))])
        states[i] = s
        s = Phi @ s + G0 @ (Gk @ hk + Gb @ dhk) + G1 @ (Gk @ dhk)
        h_end = hk + dhk * LD(dt)
    return OutputMap(PlateModel(p), xA, yA)(states.astype(float), h, dh)


class FMULogs:
    """The log of one fmpy FMU2*/FMU3* instance, which it instantiates with logging on: FMI 2
    through plate3dof's FMULog, FMI 3 through fmpy's logMessage callback."""

    ERROR = 3   # fmi2Error == fmi3Error

    def __init__(self, fmu, version: int):
        from plate3dof.cosim.status import FMULog

        self.version = version
        self.messages: list[tuple[int, str]] = []   # FMI 3: (status, text)
        if version == 2:
            self.log = FMULog()
            fmu.instantiate(callbacks=self.log.callbacks(), loggingOn=True)
        else:
            def log(env, status, category, message):
                self.messages.append((status, message.decode()))
            fmu.instantiate(loggingOn=True, logMessage=log)

    def errors(self) -> list[str]:
        return self.with_status(self.ERROR)

    def warnings(self) -> list[str]:
        return self.with_status(1)   # fmi2Warning == fmi3Warning

    def with_status(self, status: int) -> list[str]:
        if self.version == 2:
            return [m for _, s, _, m in self.log.messages if s == status]
        return [m for s, m in self.messages if s == status]
