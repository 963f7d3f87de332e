"""Checks of a compiled scenario against model descriptions (FMUs built here, not runnable)."""
import pytest

from cases import CASE_A, write
from fakefmu import fake_fmu, grid_fmu, network_fmu, vsc_fmu
from harness.errors import UserError
from harness.master.system import PortMap
from harness.scenario.load import load
from harness.scenario.powersystem import compile_scenario
from harness.scenario.verify import check_system

FMUS = ('[grid]\nfmu = "grid.fmu"\n', '[network]\nfmu = "net.fmu"\n\n[grid]\n')


def scenario(tmp_path, text=CASE_A, vsc=None, extra_converter=""):
    grid_fmu(tmp_path / "grid.fmu")
    network_fmu(tmp_path / "net.fmu", 1)
    if vsc is None:
        vsc_fmu(tmp_path / "vsc.fmu")
    text = text.replace("[grid]\n", '[network]\nfmu = "net.fmu"\n\n[grid]\nfmu = "grid.fmu"\n', 1)
    text = text.replace('rating_mw = 2.0', 'rating_mw = 2.0\nfmu = "vsc.fmu"\n' + extra_converter)
    loaded = load(write(tmp_path, text))
    return loaded, compile_scenario(loaded, export_missing=False)


def problems(tmp_path, **kw):
    loaded, compiled = scenario(tmp_path, **kw)
    with pytest.raises(UserError) as info:
        check_system(loaded, compiled)
    return str(info.value)


def test_reference_layout_passes(tmp_path):
    loaded, compiled = scenario(tmp_path)
    checked = check_system(loaded, compiled)
    vsc = checked.system.components[2]
    assert vsc.ports == {} and vsc.steady_state == ("delta0", "u_q")


def test_missing_fmu(tmp_path):
    loaded, compiled = scenario(tmp_path)
    (tmp_path / "vsc.fmu").unlink()
    with pytest.raises(UserError, match=r"case.toml:\d+: vsc1: .*vsc.fmu: FMU file not found"):
        check_system(loaded, compiled)


@pytest.mark.parametrize("kind, kwargs, message", [
    ("me", {"cosim": False}, "model-exchange only FMU"),
    ("fmi1", {"fmi_version": "1.0"}, "FMI version 1.0; the master runs FMI 2.0 and FMI 3.0"),
    ("fmi4", {"fmi_version": "4.0"}, "FMI version 4.0; the master runs FMI 2.0 and FMI 3.0"),
    ("nobin", {"binary": False}, r"no linux64 binary \(binaries/linux64/m.so missing; no binaries at all\)"),
])
def test_unusable_fmus(tmp_path, kind, kwargs, message):
    fake_fmu(tmp_path / "vsc.fmu", [("u_re", "input"), ("i_re", "output")], **kwargs)
    with pytest.raises(UserError, match=message):
        loaded, compiled = scenario(tmp_path, vsc=False)
        check_system(loaded, compiled)


def test_not_a_zip(tmp_path):
    (tmp_path / "vsc.fmu").write_text("hello")
    with pytest.raises(UserError, match="not an FMU"):
        check_system(*scenario(tmp_path, vsc=False))


def test_unknown_parameter_suggests(tmp_path):
    msg = problems(tmp_path, extra_converter="parameters = { Tcc = 0.0 }\n")
    assert "vsc1: vsc.fmu has no parameter 'Tcc' (did you mean 'Tc'?)" in msg


def test_vendor_names_without_mapping(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", rename={"u_re": "Vt_re", "u_im": "Vt_im"})
    msg = problems(tmp_path, vsc=False)
    assert "vsc.fmu has no 'u_re' port (map it with ports = { u_re = \"...\" }) " \
        "(did you mean 'Vt_re'?)" in msg


def test_vendor_mapping_and_si_scaling(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", rename={"u_re": "Vt_re", "u_im": "Vt_im", "i_re": "I_re",
                                          "i_im": "I_im", "delta0": "theta0"},
            units={"u_re": "kV", "u_im": "kV", "i_re": "A", "i_im": "A"})
    extra = ('ports = { u_re = "Vt_re", u_im = "Vt_im", i_re = "I_re", i_im = "I_im", '
             'delta0 = "theta0" }\nunits = { v_base = 563.4, s_base = 2e6 }\n')
    loaded, compiled = scenario(tmp_path, vsc=False, extra_converter=extra)
    vsc = check_system(loaded, compiled).system.components[2]
    i_base = 2e6 / (1.5 * 563.4)                     # amplitude-invariant phasors: S = 3/2 V I
    # kV signals: contract = value[kV] * 1000 / v_base
    assert vsc.ports["u_re"] == PortMap("Vt_re", pytest.approx(1000 / 563.4, rel=1e-12))
    assert vsc.ports["i_im"] == PortMap("I_im", pytest.approx(1 / i_base, rel=1e-12))
    assert vsc.ports["u_q"].scale == pytest.approx(1 / 563.4, rel=1e-12)  # undeclared unit
    assert "i_d" in vsc.ports and "f_pll" not in vsc.ports
    assert vsc.steady_state == ("theta0", "u_q") and "theta0" in vsc.parameters


def test_unit_mismatch_si_port_without_scaling(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", units={"u_re": "V", "u_im": "V"})
    msg = problems(tmp_path, vsc=False)
    assert "unit mismatch: 'u_re' is in V but the contract 'u_re' is p.u." in msg


def test_unit_mismatch_scaling_on_pu_port(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", units={"i_re": "1"})
    msg = problems(tmp_path, vsc=False, extra_converter="units = { v_base = 563.4 }\n")
    assert "units (SI scaling) given but 'i_re' is declared in '1' (p.u.)" in msg


def test_unit_mismatch_dimension(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", units={"u_re": "A"})
    msg = problems(tmp_path, vsc=False, extra_converter="units = { v_base = 563.4 }\n")
    assert "'u_re' is in A, a current, but the contract 'u_re' is a voltage" in msg


def test_wrong_causality(tmp_path):
    vsc_fmu(tmp_path / "vsc.fmu", rename={"i_re": "u_d"}, drop=("u_d",))
    msg = problems(tmp_path, vsc=False, extra_converter='ports = { i_re = "u_re" }\n')
    assert "'u_re' (contract 'i_re') is an input; the contract needs an output" in msg


def test_dangling_input_of_a_generic_component(tmp_path):
    fake_fmu(tmp_path / "gain.fmu", [("k", "parameter"), ("x", "input"), ("y", "output")])
    text = CASE_A + '\n[[components]]\nname = "g"\nfmu = "gain.fmu"\n'
    msg = problems(tmp_path, text=text)
    assert "dangling input g.x: no connection drives it" in msg


def test_connections_and_events_and_outputs(tmp_path):
    fake_fmu(tmp_path / "gain.fmu", [("k", "parameter", "tunable"), ("c", "parameter"),
                                     ("x", "input"), ("y", "output")])
    text = (CASE_A + '\n[[components]]\nname = "g"\nfmu = "gain.fmu"\n'
            '[[connections]]\nfrom = "vsc1.u_qq"\nto = "g.x"\n'
            '[[connections]]\nfrom = "vsc.u_q"\nto = "g.x"\n'
            '[[events]]\ntime = 0.3\ntarget = "g.c"\nvalue = 1.0\n'
            '[[events]]\ntime = 0.3\ntarget = "g.k"\nvalue = 1.0\n')
    text = text.replace("stop = 1.0", 'stop = 1.0\noutput = { variables = ["g.yy"] }')
    msg = problems(tmp_path, text=text)
    assert "connection source 'vsc1.u_qq': vsc.fmu has no output 'u_qq' (did you mean 'u_q'?)" in msg
    assert "no instance 'vsc' (did you mean 'vsc1'?)" in msg
    assert "g.x is driven by more than one connection" in msg
    assert "event target 'g.c' is a fixed parameter" in msg
    assert "'g.k'" not in msg                          # a tunable parameter is a fine target
    assert "output variable 'g.yy'" in msg and "'y'" in msg


GENERIC = """\
[[components]]
name = "src"
fmu = "src.fmu"
parameters = { k = 2.0 }
steady_state = ["k", "y"]

[[components]]
name = "sink"
fmu = "sink.fmu"
ports = { input = "x_in" }

[[connections]]
from = "src.y"
to = "sink.input"
gain = 2.5
offset = -1.0

[[events]]
time = 0.125
target = "src.k"
value = 3

[simulation]
stop = 0.5
step = 1e-3
coupling = "jacobi"
algebraic_loops = "delay"
initialization = "none"
output = { interval = 0.01, variables = ["sink.out"] }
"""


def test_generic_scenario(tmp_path):
    fake_fmu(tmp_path / "src.fmu", [("k", "parameter", "tunable"), ("y", "output")])
    fake_fmu(tmp_path / "sink.fmu", [("x_in", "input"), ("out", "output")])
    loaded = load(write(tmp_path, GENERIC))
    compiled = check_system(loaded, compile_scenario(loaded))
    system = compiled.system
    assert compiled.power is None and compiled.converters == ()
    src, sink = system.components
    assert src.parameters == {"k": 2.0} and src.steady_state == ("k", "y")
    assert sink.ports == {"input": PortMap("x_in")}
    (con,) = system.connections
    assert (con.source, con.target, con.gain, con.offset) == ("src.y", "sink.input", 2.5, -1.0)
    assert system.events[0].time == 0.125 and system.events[0].value == 3.0
    o = system.options
    assert (o.coupling, o.algebraic_loops, o.initialization, o.output_interval, o.outputs) == \
        ("jacobi", "delay", "none", 0.01, ("sink.out",))


def test_output_patterns_expand_to_the_matching_outputs(tmp_path):
    text = CASE_A.replace("[simulation]\nstop = 1.0\n", '[simulation]\nstop = 1.0\n\n'
                          '[simulation.output]\nvariables = ["*.f_pll", "grid.u_*", "vsc1.u_q", '
                          '"vsc?.f_pll"]\n')
    loaded, compiled = scenario(tmp_path, text=text)
    outputs = check_system(loaded, compiled).system.options.outputs
    # in the order given, each name once, instances then FMU variable order within a pattern
    assert outputs == ("vsc1.f_pll", "grid.u_re", "grid.u_im", "vsc1.u_q")


def test_output_pattern_matching_nothing_names_the_line(tmp_path):
    text = CASE_A.replace("[simulation]\nstop = 1.0\n", '[simulation]\nstop = 1.0\n\n'
                          '[simulation.output]\nvariables = ["*.fpll"]\n')
    message = problems(tmp_path, text=text)
    written = (tmp_path / "case.toml").read_text().splitlines()
    line = written.index('variables = ["*.fpll"]') + 1
    assert message.startswith(f"{tmp_path / 'case.toml'}:{line}: output pattern '*.fpll' matches "
                              "no output")
