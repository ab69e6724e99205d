"""The native FMUs against the FMI contract (issue 33), judged by tests/fuzz/contract_fuzz.c:
random call sequences whose every call is judged by oracles that do not come from the FMU's
code (the standards' allowed-call tables transcribed from their text, finite differences with
kink detection, one step against two half steps, FMU-state round trips across instances and
interface types, NULL arrays, a time limit per call, ASan + UBSan). What the fuzzer knows of a
model it reads from the modelDescription the project builds (tests/fuzz_support.py
contract_table), never from the glue's headers. tests/fuzz/run_contract.py runs the campaign.
"""
from __future__ import annotations

import pytest

from fuzz_support import (build_contract_fuzzer, contract_table, counters, have_gcc, run,
                          sanitizer_report, write_sources)

pytestmark = pytest.mark.skipif(not have_gcc(), reason="needs the system gcc with ASan/UBSan")

# the finding kinds of contract_fuzz.c (its FINDINGS list): each must be 0
FINDINGS = ("forbidden", "refused", "changed", "unlogged", "nonfinite", "nominal",
            "deriv_mismatch", "set_get", "count_mismatch", "past_stop", "dirder",
            "dirder_refused", "dirder_refused_param", "adjoint", "split", "roundtrip",
            "cross_type", "tampered_accepted", "null_accepted", "null_n0_refused", "slow",
            "memory")
# one step against two half steps, steps without an event (the fuzzer loosens it to 1e-6 where a
# Boolean output such as a contact flag changed over the step): the plate's exact stepper
# 1e-12 of each output's magnitude, the wheelsets' (wheel-rail stiffness 1e9 N/m) 1e-10
SPLIT_TOL = {"plate": 1e-12, "plate_unilateral": 1e-12, "wheelset": 1e-10,
             "wheelset_spring": 1e-10, "wheelset_unilateral": 1e-10}
# a few hundred sequences each: the plate both FMI versions, the contacts and the wheelsets
SHORT = [("plate", 2, 300), ("plate", 3, 300), ("plate_unilateral", 2, 150),
         ("plate_unilateral", 3, 150), ("wheelset_unilateral", 2, 150),
         ("wheelset_spring", 3, 150)]


@pytest.fixture(scope="module")
def contract(tmp_path_factory):
    built = {}

    def get(model: str, version: int):
        if (model, version) not in built:
            built[model, version] = build_contract_fuzzer(
                model, version, tmp_path_factory.mktemp(f"contract_{model}{version}"))
        return built[model, version]
    return get


def _run(exe, seed, n, tol):
    r = run(exe, str(seed), str(n), repr(tol), timeout=600)
    report = sanitizer_report(r.stderr)
    assert report is None, (report, r.stderr[-3000:])
    return r, counters(r.stdout)


@pytest.mark.parametrize("model, version, n", SHORT)
def test_contract_short_run(contract, model, version, n):
    r, c = _run(contract(model, version), 33, n, SPLIT_TOL[model])
    assert "hung" not in c, r.stdout
    assert c["sequences"] == n and c["calls"] > 50 * n, r.stdout
    # the oracles ran: derivatives checked, steps split (CS), states moved and tampered with,
    # NULLs passed
    assert c["fd_checks"] > 0 and c["roundtrips"] > 0 and c["tampered_refused"] > 0, r.stdout
    assert c["splits"] > 0 and c["null_checks"] > 0 and c["bytes_swept"] > 0, r.stdout
    found = {k: c[k] for k in FINDINGS if c[k]}
    assert not found, (found, r.stderr[-4000:])


def test_contract_table_from_the_model_description():
    """The table the fuzzer judges by is the modelDescription's: the plate's states and
    derivatives (derivative= attributes), its inputs without initial in FMI 2 and with the
    default initial = exact in FMI 3, the ramp pairs h_j/dh_j."""
    t2, t3 = contract_table("plate", 2), contract_table("plate", 3)
    assert "#define CM_N_STATES 6" in t2 and "#define CM_N_INDICATORS 4" in t2
    assert '{"h1", 32u, \'R\', \'i\', \'c\', 0, 0.0}' in t2
    assert '{"h1", 32u, \'R\', \'i\', \'c\', \'e\', 0.0}' in t3
    assert "CM_RAMP_VALUE[] = {32u, 33u, 34u, 35u}" in t2
    assert "CM_RAMP_RATE[] = {36u, 37u, 38u, 39u}" in t2


def test_contract_is_reproducible(contract):
    exe = contract("plate", 2)
    a = run(exe, "5", "40", "1e-12")
    b = run(exe, "5", "40", "1e-12")
    c = run(exe, "6", "40", "1e-12")
    same = [k for k in counters(a.stdout) if k != "max_call_us"]   # (a time)
    assert [counters(a.stdout)[k] for k in same] == [counters(b.stdout)[k] for k in same]
    assert counters(a.stdout)["calls"] != counters(c.stdout)["calls"]


def _plant(src, name, old, new):
    text = (src / name).read_text()
    assert old in text, (name, old)
    (src / name).write_text(text.replace(old, new, 1))


def test_contract_catches_planted_defects(tmp_path):
    """The judge can fail: defects of issues 17 and 33 put back into a copy of the sources
    (SetContinuousStates allowed in Event Mode, a serialized state's checksum not checked, a
    refused SetReal that applies its first values) are each caught by their oracle."""
    src = write_sources("plate", 2, tmp_path)
    _plant(src, "fmi2Functions.c", "#define MASK_fmi2SetContinuousStates (FOR_ME | CONT)",
           "#define MASK_fmi2SetContinuousStates (FOR_ME | EVENT | CONT)")
    _plant(src, "instance.c", "    if (h.checksum != inst_", "    if (0 && h.checksum != inst_")
    _plant(src, "instance.c", "        inputsOnly = false;\n",
           "        inputsOnly = false;\n"
           "        for (size_t k = 0; k < i; k++) comp->st.values[vr[k]] = value[k];\n")
    exe = build_contract_fuzzer("plate", 2, tmp_path, src=src)
    r = run(exe, "1", "200", "1e-12", timeout=600)
    c = counters(r.stdout)
    assert r.returncode == 3, r.stdout
    assert c["forbidden"] > 0 and c["tampered_accepted"] > 0 and c["changed"] > 0, r.stdout
