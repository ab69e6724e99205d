"""The native FMUs against careless and hostile hosts (issue 17), judged by the fuzzer
tests/fuzz/fmi_fuzz.c compiled with each model's own sources and AddressSanitizer +
UndefinedBehaviorSanitizer (tests/fuzz_support.py).

- One regression case per defect of issue 17 (each fails on the glue before the fix: tampered
  saved states overflow the heap or load an invalid bool, a step past stopTime is accepted, the
  Init-mode Jacobian misses the equilibrium's dependence on h, a refused set is half applied,
  calls outside the state table are accepted, NULL instances are not explained, NaN outputs
  read with OK, saved states leak). The references are independent of the FMU: finite
  differences of its own outputs, the standard's state table, LeakSanitizer.
- One regression case per finding of issue 33 that concerns the glue (each fails on the glue of
  commit 215966b): a refused event update that switched contacts (newdiscrete-null), calls the
  standard allows refused (init-mode-calls, set-state-variable) or forbids accepted
  (event-mode-settime, number-of-outside), model exchange past stopTime (me-stop-time), a
  saved state's header outside its checksum (state-header), non-finite event indicators and
  initial states read with OK (nonfinite-indicators). References: the standards' text (FMI
  2.0.4 section 3.2.3, FMI 3.0.2 sections 2.2.1, 2.3 and 3.2.1), closed forms (a plate at rest
  in equilibrium has zero derivatives; the derivative of a state that is another state's
  derivative is that state).
- A short seeded fuzz run per model and FMI version: random legal and illegal call sequences
  with hostile values and corrupted or forged serialized states, judged against the fuzzer's own
  copy of the standard's state tables (tests/fuzz/run_fuzz.py runs the long one).
- The state tables of fmi2Functions.c / fmi3Functions.c equal the table in docs/native_fmu.md.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from fuzz_support import (FUZZ_MODELS, build_fuzzer, compile_fuzzer, counters, have_gcc, run,
                          sanitizer_report, write_sources)

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "fmu_src" / "native"
pytestmark = pytest.mark.skipif(not have_gcc(), reason="needs the system gcc with ASan/UBSan")

# issue 33: a long unilateral step's time limit and step-split oracle (finding 3; long-step-ramp:
# the contract fuzzer's step of 1e6 s under ramped inputs within a CPU-time limit), derivatives
# of every unknown against finite differences of the FMU's own outputs with kink detection
# (findings 7, 8, 9), GetDerivatives = GetReal of the derivatives (finding 12)
MODEL_CASES = ("long-step", "long-step-ramp", "derivatives-all-unknowns",
               "wheelset-init-derivatives", "unilateral-derivatives", "derivatives-one-computation",
               # a wheel opened by its rail before any step (fails on the model.c of int a480a35)
               "wheelset-open-contact-derivatives",
               # the Zeno rule's step within the per-call limit (a work budget; 2.8 s of CPU before)
               "zeno-step-cost",
               # its exponentials weighed by their squarings (e0 = 1e20 m: 140 squarings each;
               # 2.3 s of CPU and OK with every exponential counted alike, the model.c of 1c08f4b)
               "zeno-squarings-cost",
               # a landing from inside the Zeno gate counted from its zero, not the step start
               # (the split finding n_liftoff_L 8 / 9; fails on the model.c of ea8eb19)
               "grazing-landing")
PLATE_CASES = ("state-counters", "state-body", "stop-time", "init-jacobian", "atomic-set",
               "state-table", "instantiate-logged", "nonfinite-outputs", "states-freed", "adjoint-null",
               # issue 33, findings 4, 5, 6, 10, 11 (each fails on the glue of commit 215966b)
               "init-mode-calls", "set-state-variable", "event-mode-settime", "number-of-outside",
               "me-stop-time", "state-header", "nonfinite-indicators", *MODEL_CASES,
               "parameter-derivatives")
# the wheelsets (force- and motion-coupled, and the force-coupled one unilateral by default) and
# the plate unilateral by default
WHEELSET_MODELS = tuple(m for m in ("wheelset", "wheelset_unilateral", "wheelset_spring",
                                    "plate_unilateral") if m in FUZZ_MODELS)
# the cases that apply to a model without inputs, states or tunable parameters
SOURCE_CASES = ("state-body", "stop-time", "instantiate-logged", "states-freed", "adjoint-null")
# model exchange with unilateral contacts (event indicators that change sign, contacts that
# switch in the event update): issue 33 findings 2, 4, 5, 6, 10, 11 on the plate and a wheelset
UNILATERAL_CASES = ("newdiscrete-null", "nonfinite-indicators", "me-stop-time",
                    "event-mode-settime", "number-of-outside", "state-header", "set-state-variable")


@pytest.fixture(scope="module")
def fuzzers(tmp_path_factory):
    built = {}

    def get(model: str, version: int) -> Path:
        if (model, version) not in built:
            built[model, version] = build_fuzzer(model, version,
                                                 tmp_path_factory.mktemp(f"{model}{version}"))
        return built[model, version]
    return get


def _clean(r, what):
    report = sanitizer_report(r.stderr)
    assert report is None, (what, report, r.stderr[-3000:])


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("case", PLATE_CASES)
def test_plate_regression_case(fuzzers, version, case):
    r = run(fuzzers("plate", version), "case", case)
    _clean(r, case)
    lines = r.stdout.splitlines()
    assert lines and r.returncode == 0, (r.returncode, r.stdout, r.stderr[-2000:])
    assert all(line.startswith(("PASS", "SKIP")) for line in lines), r.stdout


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("case", SOURCE_CASES)
def test_source_regression_case(fuzzers, version, case):
    r = run(fuzzers("source_iso8608", version), "case", case)
    _clean(r, case)
    assert r.returncode == 0 and r.stdout, (r.stdout, r.stderr[-2000:])
    assert all(line.startswith(("PASS", "SKIP")) for line in r.stdout.splitlines()), r.stdout


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", ["plate_unilateral", "wheelset_unilateral"])
@pytest.mark.parametrize("case", UNILATERAL_CASES)
def test_unilateral_regression_case(fuzzers, model, version, case):
    r = run(fuzzers(model, version), "case", case)
    _clean(r, case)
    lines = r.stdout.splitlines()
    assert lines and r.returncode == 0, (r.returncode, r.stdout, r.stderr[-2000:])
    assert all(line.startswith(("PASS", "SKIP")) for line in lines), r.stdout
    if case == "newdiscrete-null":   # a contact is switched: the case is not skipped
        assert all(line.startswith("PASS") for line in lines), r.stdout


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("case", MODEL_CASES)
@pytest.mark.parametrize("model", WHEELSET_MODELS)
def test_wheelset_regression_case(fuzzers, model, version, case):
    r = run(fuzzers(model, version), "case", case, timeout=300)
    _clean(r, case)
    lines = r.stdout.splitlines()
    assert lines and r.returncode == 0, (r.returncode, r.stdout, r.stderr[-2000:])
    assert all(line.startswith(("PASS", "SKIP")) for line in lines), r.stdout


# a short run per model: the plate and one source of each FMI version in full, the rest briefly
SHORT = [("plate", 2, 400), ("plate", 3, 400), ("plate_unilateral", 3, 200),
         ("wheelset_unilateral", 3, 200),
         ("source_iso8608", 2, 200), ("source_obstacles", 3, 200), *((m, 2, 60) for m in FUZZ_MODELS
                                         if m not in ("plate", "source_iso8608"))]


@pytest.mark.parametrize("model, version, n", SHORT)
def test_short_fuzz_run(fuzzers, model, version, n):
    r = run(fuzzers(model, version), "fuzz", "17", str(n), timeout=600)
    _clean(r, model)
    c = counters(r.stdout)
    assert c["sequences"] == n and c["calls"] > 10 * n, r.stdout
    for key in ("forbidden", "changed", "unlogged", "nonfinite", "mismatch"):
        assert c[key] == 0, (key, r.stdout, r.stderr[-3000:])
    assert c["errors"] > 0 and c["deserialized"] > 0, r.stdout   # the hostile part ran
    assert r.returncode == 0, r.stderr[-3000:]


def test_fuzzer_catches_planted_defects(tmp_path):
    """The judge can fail: a glue that applies a refused SetReal's first values and allows
    SetContinuousStates in event mode (two defects of issue 17 put back) is caught."""
    src = write_sources("plate", 2, tmp_path)
    glue = (src / "instance.c").read_text()
    planted = glue.replace("        inputsOnly = false;\n", "        inputsOnly = false;\n"
                           "        for (size_t k = 0; k < i; k++) comp->st.values[vr[k]] = value[k];\n")
    assert planted != glue
    (src / "instance.c").write_text(planted)
    fmi2 = (src / "fmi2Functions.c").read_text()
    loose = fmi2.replace("#define MASK_fmi2SetContinuousStates (FOR_ME | CONT)",
                         "#define MASK_fmi2SetContinuousStates (FOR_ME | EVENT | CONT)")
    assert loose != fmi2
    (src / "fmi2Functions.c").write_text(loose)
    # 1000 sequences: an ME host past stopTime cannot enter event mode (issue 33 finding 6), so
    # event mode, where the planted SetContinuousStates is caught, is rarer than it was
    r = run(compile_fuzzer(src, 2, tmp_path / "fuzz"), "fuzz", "1", "1000")
    c = counters(r.stdout)
    assert c["changed"] > 0 and c["forbidden"] > 0 and r.returncode == 3, r.stdout


def test_fuzz_is_reproducible(fuzzers):
    a = run(fuzzers("plate", 2), "fuzz", "5", "50")
    b = run(fuzzers("plate", 2), "fuzz", "5", "50")
    c = run(fuzzers("plate", 2), "fuzz", "6", "50")
    assert a.stdout == b.stdout and counters(a.stdout)["calls"] != counters(c.stdout)["calls"]


# ---- the state tables: code and documentation --------------------------------------------------

STATE_COLUMNS = {"INST": "Instantiated", "INIT": "Initialization", "EVENT": "Event",
                 "CONT": "Continuous-time", "STEP": "Step", "TERM": "Terminated"}


def code_masks(version: int) -> dict[str, set[str]]:
    """{function: the states (and FOR_CS/FOR_ME) its MASK_ allows} from fmiNFunctions.c."""
    text = (NATIVE / f"fmi{version}Functions.c").read_text()
    aliases = {"ALL": set(STATE_COLUMNS), "GETTERS": {"INIT", "EVENT", "CONT", "STEP", "TERM"}}
    masks = {}
    for name, expr in re.findall(r"^#define MASK_(fmi\d\w+)\s+(.+?)(?:/\*.*)?$", text, re.M):
        words = set(re.findall(r"[A-Z_]+", expr))
        states = set()
        for w in words:
            states |= aliases.get(w, {w})
        masks[name] = states
    return masks


def doc_masks(version: int) -> dict[str, set[str]]:
    """The same from the table under "State table (FMI N)" in docs/native_fmu.md."""
    text = (ROOT / "docs" / "native_fmu.md").read_text()
    section = text.split(f"### State table (FMI {version}.0)", 1)[1].split("\n### ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `fmi")]
    header = next(line for line in section.splitlines() if line.startswith("| Function"))
    cols = [c.strip() for c in header.strip("|").split("|")][1:]
    key = {v: k for k, v in STATE_COLUMNS.items()}
    masks = {}
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        name = cells[0].strip("`")
        states = {key[col] for col, cell in zip(cols, cells[1:]) if col in key and cell == "x"}
        iface = dict(zip(cols, cells[1:])).get("For", "")
        if iface == "CS":
            states.add("FOR_CS")
        elif iface == "ME":
            states.add("FOR_ME")
        masks[name] = states
    return masks


@pytest.mark.parametrize("version", [2, 3])
def test_state_table_documented(version):
    code, doc = code_masks(version), doc_masks(version)
    assert len(code) > 30
    assert code == doc


@pytest.mark.parametrize("version", [2, 3])
def test_every_fmi_function_checks_its_mask(version):
    """Each exported fmiN function with an instance begins with CHECK(its name) or hands its
    mask to the glue function that checks it (the calls of every step: one check, not two)."""
    text = (NATIVE / f"fmi{version}Functions.c").read_text()
    masks = code_masks(version)
    defined = re.findall(rf"^fmi{version}Status (fmi{version}\w+)\(", text, re.M)
    defined += re.findall(r"^NO_SUCH_TYPE\((fmi3\w+),", text, re.M)
    assert len(defined) > 30
    for name in defined:
        assert name in masks, name
    for name in re.findall(rf"^fmi{version}Status (fmi{version}\w+)\(", text, re.M):
        body = text.split(f"fmi{version}Status {name}(", 1)[1].split("{", 1)[1]
        checked = body.lstrip().startswith(f"CHECK({name});")
        passed_down = f"MASK_{name}," in body.split("\n}", 1)[0]   # the hot calls: inst_* checks
        assert checked or passed_down, name
