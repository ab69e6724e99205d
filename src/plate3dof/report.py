"""Key figures of a run and the paper-style plots (figs. 3 to 6: w and w1..w4 against time).

Plotting imports matplotlib lazily, so the library itself needs only numpy and scipy.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

KEY_FIGURES = ("peak_w", "peak_phi_x", "peak_phi_y", "min_Q", "max_Q", "max_unload", "liftoff",
               "rms_ddw")
KEY_UNITS = {"peak_w": "m", "peak_phi_x": "rad", "peak_phi_y": "rad", "min_Q": "N", "max_Q": "N",
             "max_unload": "1", "liftoff": "bool", "rms_ddw": "m/s2"}


def key_figures(columns: Mapping[str, np.ndarray]) -> dict[str, float | bool | np.ndarray]:
    """Per run: peak |w|, |phi_x|, |phi_y|, min and max wheel load, max unloading ratio,
    whether any wheel load went below 0, RMS vertical acceleration of T. `columns` maps output
    names to histories with time on the last axis (a Result, a structured array or a dict all
    work); leading axes are runs, and a single run gives plain floats and a bool."""
    col = lambda n: np.asarray(columns[n], dtype=float)  # noqa: E731
    Q = np.stack([col(f"Q{j}") for j in range(1, 5)], axis=-1)          # (..., N, 4)
    unload = np.stack([col(f"unload{j}") for j in range(1, 5)], axis=-1)
    figs = {
        "peak_w": np.abs(col("w")).max(axis=-1),
        "peak_phi_x": np.abs(col("phi_x")).max(axis=-1),
        "peak_phi_y": np.abs(col("phi_y")).max(axis=-1),
        "min_Q": Q.min(axis=(-2, -1)),
        "max_Q": Q.max(axis=(-2, -1)),
        "max_unload": unload.max(axis=(-2, -1)),
        "liftoff": (Q < 0).any(axis=(-2, -1)),
        "rms_ddw": np.sqrt(np.mean(col("ddw") ** 2, axis=-1)),
    }
    if figs["peak_w"].ndim == 0:
        return {k: bool(v) if k == "liftoff" else float(v) for k, v in figs.items()}
    return figs


# How the tables show each key figure: the unit in the header and the factor from SI; the same
# units as the plots beside them (displacements in mm, angles in mrad, loads in N)
TABLE_UNITS: dict[str, tuple[str, float]] = {
    "peak_w": ("mm", 1e3), "peak_phi_x": ("mrad", 1e3), "peak_phi_y": ("mrad", 1e3),
    "min_Q": ("N", 1.0), "max_Q": ("N", 1.0), "max_unload": ("", 1.0), "liftoff": ("", 1.0),
    "rms_ddw": ("m/s2", 1.0)}


def header(name: str, unit: str) -> str:
    """A column header with its unit, 'peak_w [mm]'; unitless quantities ('' or '1') bare."""
    return f"{name} [{unit}]" if unit and unit != "1" else name


def figure_columns(figs: Mapping[str, object],
                   units: Mapping[str, tuple[str, float]] | None = None) -> dict[str, object]:
    """Key figures as table columns: headers with units, values scaled to them (TABLE_UNITS,
    updated by `units`), in KEY_FIGURES order."""
    table_units = {**TABLE_UNITS, **(units or {})}
    out: dict[str, object] = {}
    for k in KEY_FIGURES:
        if k in figs:
            unit, scale = table_units[k]
            v = figs[k]
            out[header(k, unit)] = bool(v) if k == "liftoff" else float(v) * scale  # type: ignore[arg-type]
    return out


def write_table(rows: Sequence[Mapping[str, object]], path: Path, caption: str | None = None,
                units: Mapping[str, str] | None = None) -> Path:
    """CSV of run rows (dicts with the same keys), plus a Markdown twin for reading (with the
    caption above the table, e.g. what the run's amplitude was). `units`: name -> unit, shown
    in both headers as 'name [unit]' (the console's headers). Every table has a `warnings`
    column (the runs' validity flags; empty when there are none)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [{**r, "warnings": r.get("warnings", "")} for r in rows]
    names = list(rows[0])
    keys = [header(k, (units or {}).get(k, "")) for k in names]
    rows = [{h: r[k] for h, k in zip(keys, names)} for r in rows]
    with path.open("w", newline="") as f:
        wr = csv.DictWriter(f, keys)
        wr.writeheader()
        wr.writerows(rows)

    def fmt(v: object) -> str:
        return f"{v:.5g}" if isinstance(v, float) else str(v)

    md = [caption, ""] if caption else []
    md += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(fmt(r[k]) for k in keys) + " |" for r in rows]
    path.with_suffix(".md").write_text("\n".join(md) + "\n")
    return path


# Four curves that may coincide (symmetric supports) stay told apart: line style and marker,
# the markers of each curve offset so they do not sit on one another
LINE_STYLES = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "v"))
REF_COLOR, REF_DASH = "0.45", (0, (8, 2, 1, 2, 1, 2))   # reference levels: grey, dash-dot-dot
# the gravity centre T in legends and titles, said once where a newcomer meets it
T_LABEL = "w (T: gravity centre)"
# the paper's angle signs (docs/model.md), opposite to ISO 8855's: said in every legend
ROLL_LABEL = "phi_x (roll; > 0: left side down)"
PITCH_LABEL = "phi_y (pitch; > 0: front up)"

Curve = tuple             # (legend label, values against t[, "body" | "ref"])
Panel = tuple[str, Sequence[Curve]]             # (y axis label with unit, curves)


def _draw_panel(ax, t: np.ndarray, panel: Panel, title: str | None = None) -> None:
    ylabel, curves = panel
    n, i = len(t), 0
    for label, y, *kind in curves:
        if kind == ["body"]:          # the body's own motion (w of T): bold black, beneath
            ax.plot(t, y, "k", lw=2.5, label=label)
            continue
        if kind == ["ref"]:           # a reference level (Q = 0, a limit): grey, long dashes,
            # no marker: no data curve is grey or drawn with this dash (LINE_STYLES, C0..C3)
            ax.plot(t, y, color=REF_COLOR, ls=REF_DASH, lw=1.6, label=label, zorder=1.5)
            continue
        ls, marker = LINE_STYLES[i % len(LINE_STYLES)]
        every = (i * max(n // 48, 1), max(n // 12, 1))
        ax.plot(t, y, ls=ls, marker=marker, markevery=every, ms=4, lw=1.2, mfc="none",
                label=label)
        i += 1
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    # beside the axes, never over the data
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)


def plot_panels(t: np.ndarray, rows: Sequence[Sequence[Panel]], path: Path, title: str,
                row_titles: Sequence[str] | None = None) -> Path:
    """A grid of time plots: rows of panels (each a y label with its unit and its curves),
    legends outside the axes, a shared time axis [s]."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(6.0 * n_cols + 1.5, 2.6 * n_rows + 0.8),
                             sharex=True, squeeze=False, layout="constrained")
    for i, row in enumerate(rows):
        for j, panel in enumerate(row):
            _draw_panel(axes[i, j], t, panel, row_titles[i] if row_titles and j == 0 else None)
        for j in range(len(row), n_cols):
            axes[i, j].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(title, 30 + 55 * n_cols)))   # a long title stays whole
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _has(cols: Mapping[str, np.ndarray], name: str) -> bool:
    """Whether a Result, structured array or dict has the column (a Result is no Mapping)."""
    try:
        cols[name]
        return True
    except (KeyError, ValueError, IndexError):
        return False


def plot_supports(t: np.ndarray, series: Mapping[str, Mapping[str, np.ndarray]], path: Path,
                  title: str) -> Path:
    """One row per labelled run (e.g. damped / undamped), in the manner of the paper's figs.
    3 to 6: w and w1..w4 [mm] against time, and beside them roll phi_x and pitch phi_y [mrad]
    (when the run has them)."""
    rows = []
    for cols in series.values():
        row: list[Panel] = [("displacement [mm]", [(T_LABEL, 1e3 * np.asarray(cols["w"]), "body")]
                             + [(f"w{j}", 1e3 * np.asarray(cols[f"w{j}"])) for j in range(1, 5)])]
        if _has(cols, "phi_x") and _has(cols, "phi_y"):
            row.append(("rotation [mrad]", [(ROLL_LABEL, 1e3 * np.asarray(cols["phi_x"])),
                                            (PITCH_LABEL, 1e3 * np.asarray(cols["phi_y"]))]))
        rows.append(row)
    return plot_panels(t, rows, path, title, row_titles=list(series))


# --- the paper's matrix: one row per run, the figures in the paper's order ---------------------------
# Fig. 3: the symmetric plate (M0) under E3 with damping, fig. 4 the same without; fig. 5: the
# plate loaded on its left half (M1) under E0 without damping, fig. 6 the same with.
PAPER_FIGURES: dict[str, tuple[str, str, tuple[tuple[int, bool], ...]]] = {
    "fig3_4_M0_E3": ("M0", "E3", ((3, True), (4, False))),
    "fig5_6_M1_E0": ("M1", "E0", ((5, False), (6, True))),
}


def matrix_caption(check: str) -> str:
    """What a paper-matrix table shows (both tables say the same, and what their check is)."""
    from .scenarios import PAPER_AMPLITUDE

    return (f"The paper's 72 runs on the lab plate: a Heaviside of {PAPER_AMPLITUDE * 1e3:g} mm "
            f"at t = 0 under the supports of each excitation case, the plate at rest in the "
            f"h = 0 equilibrium; peak_w is the largest |w| of the gravity centre T, peak_phi_x "
            f"and peak_phi_y of roll and pitch; wheel loads Q include the static loads; "
            f"max_unload = max "
            f"dQ/Q0 (> 1: the wheel would lift, liftoff = True); max_rel_dev: {check}, relative "
            f"to the run's peak.")


def matrix_row(sc, figs: Mapping[str, object], max_rel_dev: float,
               warnings: str = "") -> dict[str, object]:
    """One row of a paper-matrix table (a scenarios.Scenario and its key figures, its validity
    flags as validity.warnings_cell gives them): the same columns, in the same order, for every
    way the matrix is run."""
    from .scenarios import MASS_DESCRIPTIONS

    return {"run": sc.name, "mass_case": f"{sc.mass_case} ({MASS_DESCRIPTIONS[sc.mass_case]})",
            "excitation": sc.excitation_case, "damped": sc.damped, **figure_columns(figs),
            "max_rel_dev": float(max_rel_dev), "warnings": warnings}


def scenario_flags(sc, t: np.ndarray, where: str | None = None) -> str:
    """The validity flags of one paper-matrix run on the grid t (printed as warning lines when
    `where` is given), as a table cell."""
    from .validity import run_flags, warn, warnings_cell

    dt = float(t[1] - t[0])
    flags = run_flags(sc.params, dt, float(t[-1] - t[0]), "heaviside", sc.excitation.h(t), False)
    if where:
        warn(flags, f"{where} {sc.name}")
    return warnings_cell(flags)


def plot_paper_matrix(t: np.ndarray, runs: Mapping[str, Mapping[str, np.ndarray]], out: Path,
                      via: str, sheets: bool = False) -> list[Path]:
    """The paper's figures 3 to 6 (fig3_4_*.png, fig5_6_*.png, each pair in the paper's order),
    and with `sheets` one sheet per mass case and damping with all six excitation cases.
    `runs` maps scenario names (M0_E3_damped, ...) to their output columns."""
    from .scenarios import EXCITATION_CASES, MASS_CASES, MASS_DESCRIPTIONS, PAPER_AMPLITUDE

    step = f"Heaviside {PAPER_AMPLITUDE * 1e3:g} mm at t = 0"
    tag = lambda d: "damped" if d else "undamped"  # noqa: E731
    paths = []
    for name, (mc, ec, figs) in PAPER_FIGURES.items():
        series = {f"Fig. {n}: {mc}, {ec}, {'with' if d else 'without'} damping":
                  runs[f"{mc}_{ec}_{tag(d)}"] for n, d in figs}
        paths.append(plot_supports(t, series, Path(out) / f"{name}.png",
                                   f"{MASS_DESCRIPTIONS[mc]} plate, excitation {ec} ({step}), {via}"))
    if sheets:
        for mc in MASS_CASES:
            for d in (True, False):
                series = {f"{mc}, {ec}, {tag(d)}": runs[f"{mc}_{ec}_{tag(d)}"] for ec in EXCITATION_CASES}
                paths.append(plot_supports(t, series, Path(out) / f"matrix_{mc}_{tag(d)}.png",
                                           f"{MASS_DESCRIPTIONS[mc]} plate ({mc}), all excitation "
                                           f"cases, {tag(d)} ({step}), {via}"))
    return paths
