"""`plate3dof ride`: the table, its units, CSV and figure, and errors as one line."""
import csv

import pytest

from plate3dof.cli import main


def test_ride_wagon_table_csv_and_plot(tmp_path, capsys):
    out_csv, out_png = tmp_path / "ride.csv", tmp_path / "ride.png"
    rc = main(["ride", "--wagon", "--track-set", "spectrum=GERMAN_LOW", "--kmh", "--speed",
               "40:160:4", "--csv", str(out_csv), "--plot", str(out_png), "--welch", "3"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "GERMAN_LOW" in text and "N_MV_z [1]" in text and "a_w_Wb [m/s2]" in text
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == 4 * 3                        # speeds x (axle 1, mid-car, axle 2)
    assert {r["point"] for r in rows} == {"above axle 1", "mid-car", "above axle 2"}
    # physics, not formatting: the floor above the axles rides worse than mid-car at 160 km/h
    # (pitch adds to bounce there), and wheel unloading grows with speed
    # units kept in the file's headers, as on the console; speeds as typed (no 60.00000000000001)
    assert {"v_kmh [km/h]", "a_w_Wb [m/s2]", "rms_ddwA [m/s2]", "warnings"} <= set(rows[0])
    assert [r["v_kmh [km/h]"] for r in rows[:4]] == ["40.0", "80.0", "120.0", "160.0"]
    assert all(r["warnings"] == "" for r in rows)   # the wagon's band covers its modes
    at = {(r["point"], float(r["v_kmh [km/h]"])): r for r in rows}
    assert float(at["above axle 2", 160]["a_w_Wb [m/s2]"]) > float(at["mid-car", 160]["a_w_Wb [m/s2]"])
    assert float(at["mid-car", 160]["rms_unload"]) > float(at["mid-car", 40]["rms_unload"])
    assert out_png.stat().st_size > 10_000


def test_ride_plate_point_and_labels(capsys):
    assert main(["ride", "--plate", "M5", "--speed", "1", "--speed", "2", "--point",
                 "seat=0.2,0.1", "--track-set", "road_class=B"]) == 0
    text = capsys.readouterr().out
    assert "ISO 8608 class B" in text and "a_v [m/s2]" in text and "seat" in text
    assert "uncomfortable" in text                   # an ISO 2631-1 Annex C label


@pytest.mark.parametrize("argv,status,words", [
    (["ride", "--speed", "0"], 2, "parameter --speed = 0.0"),
    (["ride", "--speed", "5:1"], 2, "--speed"),
    (["ride", "--point", "seat=0.2"], 2, "--point"),
    (["ride", "--track-set", "road_class=Q"], 2, "road_class"),
    (["ride", "--track", "rail", "--track-set", "road_class=C"], 2, "road_class"),
    (["ride", "--undamped"], 2, "b1..b4"),
    (["ride", "--track-set", "n_min=2", "--track-set", "n_max=1"], 2, "n_max"),
])
def test_ride_errors_are_one_line(argv, status, words, capsys):
    assert main(argv) == status
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and err.startswith("plate3dof ride: error")


def test_ride_series_weighs_a_results_csv(tmp_path, capsys):
    """A sinusoid of 1 m/s2 at 4 Hz in a CSV: Wk-weighted RMS 0.967 / sqrt 2 (ISO 2631-1
    Table 3 at 4 Hz), crest factor sqrt 2."""
    import math

    import numpy as np

    t = np.arange(0, 40, 0.002)
    path = tmp_path / "r.csv"
    path.write_text("time,ddwA\n" + "\n".join(f"{float(a)!r},{math.sin(2 * math.pi * 4 * a)!r}" for a in t))
    assert main(["ride", "--series", str(path), "--skip", "10"]) == 0
    text = capsys.readouterr().out
    rms = float(text.split("a_w = ")[1].split()[0])
    assert rms == pytest.approx(0.967 / math.sqrt(2), rel=0.006)
    assert float(text.split("crest factor    = ")[1].split()[0]) == pytest.approx(math.sqrt(2), rel=0.01)
    assert main(["ride", "--series", str(path), "--column", "nope"]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
