"""fmi2SetInteger and fmi2SetBoolean through the isolation shim are queued like fmi2SetReal:
they send no message, reach the FMU in the order they were made before the next call that
needs an answer, and a queued set that fails is reported by that call as the set's own error,
naming the instance, the function and the FMU's message."""
from __future__ import annotations

from dataclasses import replace

import pytest

from harness.fmu import FmuArchive, Instance, isolation
from harness.fmu.errors import FmuCallError


def _session(fmu, isolated: bool):
    archive = FmuArchive(fmu)
    v = archive.variables
    inst = Instance(archive, "acme1", isolated=isolated)
    try:
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        before = isolation.messages() if isolated else 0
        inst.set(v["mode"], 3)
        inst.set(v["enable"], True)
        inst.set(v["u"], 0.5)
        inst.set(v["mode"], 4)              # the later value of the same variable wins
        sent = isolation.messages() - before if isolated else 0
        seen = inst.get([v["mode"], v["enable"], v["u"]])
        inst.exit_initialization_mode()
        inst.set(v["enable"], False)
        inst.do_step(0.0, 1e-3)
        seen += inst.get([v["enable"], v["y"]])
        inst.terminate()
    finally:
        inst.free()
    return sent, seen


def test_integer_and_boolean_sets_are_queued_and_arrive_in_order(acme):
    _, local = _session(acme, False)
    sent, isolated = _session(acme, True)
    assert local[:3] == [4, True, 0.5] and local[3] is False
    assert isolated == local
    assert sent == 0


@pytest.mark.parametrize("name, function", [("mode", "fmi2SetInteger"),
                                            ("enable", "fmi2SetBoolean")])
def test_a_queued_set_that_fails_is_reported_as_that_set(acme, name, function):
    archive = FmuArchive(acme)
    v = archive.variables
    wrong = replace(v[name], vr=7)
    what = "Integer" if name == "mode" else "Boolean"
    inst = Instance(archive, "acme1", isolated=True)
    try:
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inst.set(wrong, 1)                        # queued: no answer yet
        with pytest.raises(FmuCallError) as err:
            inst.get([v["u"]])
    finally:
        inst.free()
    text = str(err.value)
    assert text.startswith(f"acme1: {function} returned fmi2Error"), text
    assert f"acme: no {what} variable with value reference 7" in text
