"""`plate3dof plot`: a time series or a table of runs to figures."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import UsageError, _plate_columns, _read_csv


# --- plot -------------------------------------------------------------------------------------------
def cmd_plot(args) -> int:
    header, data = _read_csv(Path(args.file))
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".png")
    if "time" not in header:   # a table of runs: a sweep, the paper matrix, a ride table
        print(f"wrote {_plot_table(header, data, out, args.x, args.title, args.file)}")
        return 0
    try:
        columns = {h: np.array([float(r[i]) for r in data]) for i, h in enumerate(header)
                   if h != "warnings"}
    except ValueError as e:
        raise UsageError(f"{args.file}: a time series needs numbers in every cell ({e})") from None
    for path in _plot_series(columns, out, args.title):
        print(f"wrote {path}")
    return 0


def _plot_series(columns: dict[str, np.ndarray], out: Path, title: str | None) -> list[Path]:
    """Paper figs. 3-6: w and w1..w4 [mm] with roll and pitch [mrad] beside them
    (report.plot_supports), and a second figure (<name>_loads.png) with the wheel loads [N]
    and the unloading dQ/Q0, or for a unilateral run (columns F1..F4) the forces the contacts
    transmit and their states. Returns both files."""
    from ..report import plot_panels, plot_supports

    cols = _plate_columns(columns)
    if cols is None or "time" not in columns:
        raise ValueError("no plate outputs (w, w1..w4) and time to plot")
    t = np.asarray(columns["time"], dtype=float)
    title = title or "vertical displacement of the gravity centre T and of the supports"
    path = plot_supports(t, {"": cols}, out, title)       # the title once, above both panels
    J = [j for j in range(1, 5) if f"Q{j}" in cols]
    if all(f"F{j}" in columns for j in J):   # unilateral: what the contacts transmit (0 in flight)
        panels = [[("support force transmitted F [N]",
                    [(f"F{j}", np.asarray(columns[f"F{j}"], dtype=float)) for j in J]
                    + [("F = 0 (lifted off)", np.zeros_like(t), "ref")])]]
        if all(f"contact{j}" in columns for j in J):
            panels.append([("contact (1 closed, 0 open) [-]",
                            [(f"contact{j}", np.asarray(columns[f"contact{j}"], dtype=float))
                             for j in J])])
    else:
        panels = [[("wheel load [N]", [(f"Q{j}", cols[f"Q{j}"]) for j in J]
                    + [("Q = 0 (lift-off)", np.zeros_like(t), "ref")])]]
    if "F1" not in columns and all(f"unload{j}" in cols for j in J):
        panels.append([("unloading dQ/Q0 [-]", [(f"dQ{j}/Q0_{j}", cols[f"unload{j}"]) for j in J])])
    second = plot_panels(t, panels, path.with_name(path.stem + "_loads" + path.suffix), title)
    return [path, second]


# columns of a results table that are results (plotted on y), by name without the unit
RESULT_COLUMNS = ("peak_w", "peak_phi_x", "peak_phi_y", "min_Q", "max_Q", "max_unload",
                  "rms_ddw", "rms_ddwA", "a_w_Wk", "a_w_Wb", "a_v", "N_MV_z", "rms_unload",
                  "expected_max_unload", "P_unload_gt_limit", "P_in_duration", "utilisation",
                  "peak_unload1", "peak_unload2", "peak_unload3", "peak_unload4")
NOT_INPUTS = {"run", "status", "error", "warnings", "liftoff", "max_rel_dev", "worst_wheel",
              "comfort", "passes", "description", "source"}


def _plot_table(header: list[str], data: list[list[str]], out: Path, x: str | None,
                title: str | None, file: str | Path = "table") -> Path:
    """Results of a table of runs (a sweep table, the paper matrix's results.csv, a ride or
    wagon table) against one varied column, one panel a result column, in the table's own
    units. Runs that differ in another varied column are separate series (each its colour,
    marker and legend entry); failed runs are left out; lift-off and flagged runs are marked.
    A table without a numeric varied column puts its runs side by side, labelled."""
    from ..report import TABLE_UNITS
    from ..report import header as with_unit      # `header` here is the table's header row

    name = {h: h.split(" [")[0] for h in header}
    rows = [dict(zip(header, r)) for r in data]
    if "status" in header:
        rows = [r for r in rows if r.get("status") == "ok"]
    if not rows:
        raise UsageError(f"{file}: the table has no successful run to plot")

    def numeric(col: str) -> bool:
        try:
            [float(r[col]) for r in rows]
            return True
        except (ValueError, KeyError, TypeError):
            return False

    ys = [h for h in header if name[h] in RESULT_COLUMNS and numeric(h)]
    if not ys:
        raise UsageError(f"{file}: neither a time series (no 'time' column) nor a table of runs "
                         f"(no result column such as peak_w or a_w_Wk)")
    varying = [h for h in header if h not in ys and name[h] not in NOT_INPUTS
               and len({r[h] for r in rows}) > 1]
    if x is not None:
        match = [h for h in header if x in (h, name[h])]
        if not match:
            raise UsageError(f"--x {x!r}: no such column (columns: {', '.join(header)})")
        x = match[0]
        if not numeric(x):
            raise UsageError(f"--x {x!r}: the column is not numeric")
    else:
        x = next((h for h in varying if numeric(h)), None)
    label_of = "run" if "run" in header else None
    groups: dict[tuple, list[dict]] = {}
    others = [h for h in varying if h != x] if x is not None else []
    for r in rows:
        groups.setdefault(tuple(r[h] for h in others), []).append(r)
    # the legend names a series by its first varied columns (the sweep's own, in its order)
    shown = others[:2]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(ys)
    width = 7.5 if x is not None else max(7.5, 0.16 * len(rows) + 2)
    fig, axes = plt.subplots(n, 1, figsize=(width, 1.9 * n + 1.0), sharex=True, squeeze=False,
                             layout="constrained")
    axes = axes[:, 0]
    markers = "osD^v<>Pp*hX"
    position = {id(r): i for i, r in enumerate(rows)}
    for ax, col in zip(axes, ys):
        unit, scale = TABLE_UNITS.get(col, ("", 1.0)) if col == name[col] else ("", 1.0)
        for g, (key, rr) in enumerate(groups.items()):
            xs = (np.array([float(r[x]) for r in rr]) if x is not None
                  else np.array([position[id(r)] for r in rr], dtype=float))
            vals = np.array([float(r[col]) for r in rr]) * scale
            order = np.argsort(xs, kind="stable")
            label = (", ".join(f"{h}={r0}" for h, r0 in zip(others, key) if h in shown)
                     or "runs")
            ax.plot(xs[order], vals[order], marker=markers[g % len(markers)], ms=4,
                    ls="-" if x is not None and len(rr) > 1 else "none", lw=0.9,
                    color=f"C{g % 10}", label=label)
            lift = np.array([r.get("liftoff") == "True" for r in rr])
            flagged = np.array([bool(r.get("warnings")) for r in rr])
            if lift.any():
                ax.plot(xs[lift], vals[lift], "x", color="k", ms=7, mew=1.2,
                        label="lift-off (some Q < 0)" if g == 0 or "lift-off (some Q < 0)"
                        not in ax.get_legend_handles_labels()[1] else None)
            if flagged.any():
                ax.plot(xs[flagged], vals[flagged], "s", mfc="none", color="k", ms=9,
                        label="flagged (see the warnings column)"
                        if "flagged (see the warnings column)"
                        not in ax.get_legend_handles_labels()[1] else None)
        ax.set_ylabel(with_unit(col, unit) if unit else col, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                   title=", ".join(shown) if len(groups) > 1 else None, title_fontsize=7)
    from ..params import PARAMETER_NAMES, parameter_meta

    if x is not None:
        axes[-1].set_xlabel(with_unit(x, parameter_meta(x)["unit"]) if x in PARAMETER_NAMES
                            else x)
    else:
        labels = [str(r[label_of]) if label_of else str(i) for i, r in enumerate(rows)]
        axes[-1].set_xticks(range(len(rows)), labels, rotation=90, fontsize=6)
    fig.suptitle(title or (f"results against {x}" if x is not None else "results of each run"))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="a results CSV to paper-style figures",
                       description="Plot a time series CSV (from `run`: w and w1..w4 against "
                       "time as in the paper's figs. 3-6, plus roll, pitch and wheel loads) or a "
                       "sweep table (key figures against a varied column).")
    p.add_argument("file", help="results CSV")
    p.add_argument("--out", help="figure path (default: the CSV's name with .png)")
    p.add_argument("--x", help="sweep table: the column on the x axis (default: the first varied one)")
    p.add_argument("--title", help="figure title")
    p.set_defaults(func=cmd_plot)
