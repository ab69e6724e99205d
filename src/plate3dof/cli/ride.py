"""`plate3dof ride`: the frequency-domain ride analysis (its code: plate3dof.ride_cli)."""
from __future__ import annotations

from ..ride_cli import cmd_ride, cmd_series  # noqa: F401


def add_parser(sub) -> None:
    from ..ride_cli import add_parser as add
    from .common import _plate_args

    add(sub, _plate_args)
