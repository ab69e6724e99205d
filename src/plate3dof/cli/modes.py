"""`plate3dof modes`: natural frequencies, damping ratios, mode shapes, static loads."""
from __future__ import annotations


from .common import _params, _plate_args, _where


# --- modes -----------------------------------------------------------------------------------------
def cmd_modes(args) -> int:
    from ..model import PlateModel
    from ..modes import modes

    p = _params(args)
    m = modes(p)
    print(m.table())
    print()
    print("mode shapes (q = w [m], phi_x [rad], phi_y [rad]; largest entry +1):")
    print(f"{'':>7}" + "".join(f"{f'mode {i + 1}':>11}" for i in range(3)))
    for d, name in enumerate(("w", "phi_x", "phi_y")):
        print(f"{name:>7}" + "".join(f"{m.shapes[d, i]:11.4f}" for i in range(3)))
    q0 = PlateModel(p).static_loads
    print()
    print("static loads Q0_j [N]: " + ", ".join(f"{q:.2f}" for q in q0))
    from ..validity import static_load_flags, warn

    warn(static_load_flags(p), _where(args))
    return 0


def add_parser(sub) -> None:
    m = sub.add_parser("modes", help="natural frequencies, damping ratios, mode shapes",
                       description="Modal analysis of a parameter set: natural and damped "
                       "frequencies, damping ratios, kinetic-energy shares, mode shapes.")
    _plate_args(m)
    m.set_defaults(func=cmd_modes)
