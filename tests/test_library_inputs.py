"""The library's entry points refuse what the CLI refuses (issue 34 item 6): simulate_exact's
step, times and input arrays, time_grid's stop and step. Each a ParameterError (a ValueError)
naming the argument, its value and the rule, where main returned every t = 0 (dt = 0), ran
backwards (dt < 0), spread NaN, or failed deep inside numpy (broadcast error, IndexError)."""
import math

import numpy as np
import pytest

from plate3dof import lab_plate
from plate3dof.cli import main
from plate3dof.params import ParameterError
from plate3dof.simulate import simulate_exact, time_grid

P = lab_plate("M0")
H = np.full((11, 4), 0.005)      # a 5 mm step at t0 (E0), 11 points
DH = np.zeros((11, 4))


@pytest.mark.parametrize("unilateral", (False, True))
@pytest.mark.parametrize("dt", (0.0, -1e-3, math.nan, math.inf))
def test_step_must_be_positive_and_finite(dt, unilateral):
    with pytest.raises(ParameterError) as e:
        simulate_exact(P, H, DH, dt, unilateral=unilateral)
    assert e.value.parameter == "dt" and "dt is finite and > 0" in e.value.rule
    assert str(e.value).startswith(f"parameter dt = {dt!r} breaks the rule")


def test_start_time_must_be_finite():
    with pytest.raises(ParameterError, match=r"parameter t0 = nan breaks the rule: t0 must be finite"):
        simulate_exact(P, H, DH, 1e-3, t0=math.nan)


@pytest.mark.parametrize("which", ("h", "dh"))
def test_non_finite_input_named_with_its_row_time_and_support(which):
    h, dh = H.copy(), DH.copy()
    (h if which == "h" else dh)[7, 2] = math.nan
    with pytest.raises(ParameterError) as e:
        simulate_exact(P, h, dh, 1e-3, t0=0.5)
    assert e.value.parameter == f"{which}[7, 2]" and math.isnan(e.value.value)
    assert "t = 0.507 s, support 3" in e.value.rule      # t0 + 7 dt


@pytest.mark.parametrize("h,dh,name,shape", [
    (np.zeros((11, 3)), np.zeros((11, 3)), "h", (11, 3)),     # main: a numpy broadcast error
    (np.zeros(11), np.zeros(11), "h", (11,)),
    (H, np.zeros((5, 4)), "dh", (5, 4)),                     # main: an IndexError
    (H, np.zeros((11, 5)), "dh", (11, 5)),
    (np.zeros((0, 4)), np.zeros((0, 4)), "h", (0, 4))])
def test_input_shapes(h, dh, name, shape):
    with pytest.raises(ParameterError) as e:
        simulate_exact(P, h, dh, 1e-3)
    assert e.value.parameter == name and e.value.value == shape, str(e.value)
    assert "(N, 4)" in e.value.rule or "the shape of h" in e.value.rule


def test_valid_inputs_still_run():
    """Lists are arrays too; the result's times are t0 + k dt."""
    r = simulate_exact(P, H.tolist(), DH.tolist(), 1e-3, t0=0.25)
    assert np.allclose(r.t, 0.25 + 1e-3 * np.arange(11), rtol=0, atol=1e-15)
    assert np.all(np.isfinite(r.y))


def test_time_grid_refuses_a_stop_the_steps_miss_as_the_cli_does(capsys):
    """time_grid(1, 0.3) ended at 0.9 s. The CLI refuses `run --stop 1 --dt 0.3` (exit 2): the
    library now refuses it by the same rule, naming the same fix."""
    assert main(["run", "--stop", "1", "--dt", "0.3"]) == 2
    cli = capsys.readouterr().err
    with pytest.raises(ParameterError) as e:
        time_grid(1.0, 0.3)
    assert e.value.parameter == "dt" and e.value.value == 0.3
    assert "the run would end at 0.9 s" in str(e.value) and "dt = 0.333333 or stop = 0.9" in str(e.value)
    assert "the run would end at 0.9 s" in cli and "--dt = 0.333333 or --stop = 0.9" in cli


@pytest.mark.parametrize("stop,dt,start", [(1.0, 0.0, 0.0), (1.0, -0.1, 0.0), (math.nan, 0.1, 0.0),
                                           (0.1, 0.2, 0.0), (1.0, 0.1, math.nan), (1.0, 0.1, 1.0)])
def test_time_grid_bad_arguments(stop, dt, start):
    with pytest.raises(ParameterError):
        time_grid(stop, dt, start)


def test_time_grid_ends_at_stop_within_rounding():
    """0.3 / 0.1 = 2.9999999999999996 is 3 steps; 1 / 1e-3 is 1000; a start is kept."""
    assert len(time_grid(0.3, 0.1)) == 4 and time_grid(0.3, 0.1)[-1] == pytest.approx(0.3, abs=1e-15)
    t = time_grid(1.0, 1e-3)
    assert len(t) == 1001 and t[-1] == 1.0
    assert time_grid(2.0, 0.5, start=1.0).tolist() == [1.0, 1.5, 2.0]
