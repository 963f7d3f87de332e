"""Names of the reference GridSync FMUs' parameters and ports (fmus/README.md is the reference).

Kept in one place so that a renamed model parameter is one edit here.
"""
from __future__ import annotations

import os
from pathlib import Path

CONVERTER_INPUTS = ("u_re", "u_im")
CONVERTER_OUTPUTS = ("i_re", "i_im")
CONVERTER_MONITORS = ("f_pll", "delta", "u_d", "u_q", "u_mag", "i_d", "i_q", "frt", "a_hat", "ffc_on")
#: contract port -> physical dimension, for SI scaling of vendor converters
PORT_DIMENSION = {
    "u_re": "voltage", "u_im": "voltage", "u_d": "voltage", "u_q": "voltage", "u_mag": "voltage",
    "a_hat": "voltage",
    "i_re": "current", "i_im": "current", "i_d": "current", "i_q": "current",
    "u_a": "voltage", "u_b": "voltage", "u_c": "voltage",
    "i_a": "current", "i_b": "current", "i_c": "current",
}

#: typed converter keys of the scenario -> reference VSC parameter
VSC = {
    "kp": "kp", "ki": "ki", "sync_method": "sync_method", "delta0": "delta0",
    "id_normal": "id_normal", "iq_normal": "iq_normal",
    "id_fault": "id_fault", "iq_fault": "iq_fault", "i_max": "I_max",
    "f_nom": "f_nom", "x0": "x0",
}
VSC_DEFAULTS = {"kp": 150.0, "ki": 2500.0, "sync_method": 0}

#: grid scenario keys -> reference Grid parameter
GRID = {
    "voltage": "U_pre", "r_pu": "R", "x_pu": "X", "freq_offset_hz": "df",
    "fault_start": "t_fault", "fault_clear": "t_clear", "residual": "U_fault",
    "phase_jump": "phase_jump", "z_change": "Z_change", "r_fault": "R_fault", "x_fault": "X_fault",
}
GRID_INPUTS = ("i_re", "i_im")
GRID_OUTPUTS = ("u_re", "u_im")

#: CollectorNetwork run-time parameters: `Rb[m]`, `Xb[m]` (branch into bus m, m = 1..M) and
#: `Rt[k]`, `Xt[k]` (bus -> converter k, k = 1..N); its topology (`M`, `N`, `bus_parent[M]`,
#: `conv_bus[N]`) is structural, fixed at export
NETWORK = {"rb": "Rb", "xb": "Xb", "rt": "Rt", "xt": "Xt"}


def network_inputs(n: int) -> tuple[str, ...]:
    return ("u0_re", "u0_im") + tuple(f"i_{p}[{k}]" for k in range(1, n + 1) for p in ("re", "im"))


def network_outputs(n: int) -> tuple[str, ...]:
    return ("i0_re", "i0_im") + tuple(f"u_{p}[{k}]" for k in range(1, n + 1) for p in ("re", "im"))


def project_root() -> Path:
    return Path(__file__).resolve().parents[2]


def fmu_folder() -> Path:
    """The committed reference FMUs (`$GRIDSYNC_FMUS` overrides, e.g. for an installed package)."""
    return Path(os.environ.get("GRIDSYNC_FMUS") or project_root() / "fmus")


def modelica_folder() -> Path:
    return Path(os.environ.get("GRIDSYNC_MODELICA") or project_root() / "modelica" / "GridSync")


# ---------------------------------------------------------------------------------------------
# The EMT domain (fmus/README.md, "EMT contract"): the same instance and parameter names, the
# ports instantaneous phase quantities (per unit of the peak phase values)

EMT_FMU = {"grid": "EMT_Grid.fmu", "vsc": "EMT_VSC.fmu"}
PHASES = ("a", "b", "c")
EMT_CONVERTER_INPUTS = ("u_a", "u_b", "u_c")
EMT_CONVERTER_OUTPUTS = ("i_a", "i_b", "i_c")
#: EMT Grid parameters beyond the phasor Grid's (GRID)
EMT_GRID = {
    "f_nom": "f_nom", "fault_type": "fault_type", "r_fault": "R_fault", "b_gcp": "B_gcp",
    "r_p": "R_p", "x_p": "X_p", "h": "h",
    "u_init_re": "u_init_re", "u_init_im": "u_init_im",
    "ig_init_re": "ig_init_re", "ig_init_im": "ig_init_im",
}
#: EMT CollectorNetwork parameters beyond the phasor network's (NETWORK): shunt susceptances
#: and the initial state as phasors: bus voltages and terminal voltages (the capacitors),
#: branch and transformer currents (the inductors; from bus m to its parent, from terminal k
#: to its bus) and the GCP voltage (the history of the root branches)
EMT_NETWORK = {
    "f_nom": "f_nom", "bb": "Bb", "bt": "Bt", "rdb": "Rdb", "rdt": "Rdt", "h": "h",
    "ub_init": "ub_init", "u_init": "u_init", "ib_init": "ib_init", "it_init": "it_init",
    "u0_init": "u0_init",
}


def emt_network_inputs(n: int) -> tuple[str, ...]:
    return tuple(f"u0_{p}" for p in PHASES) + tuple(
        f"i_{p}[{k}]" for k in range(1, n + 1) for p in PHASES)


def emt_network_outputs(n: int) -> tuple[str, ...]:
    return tuple(f"i0_{p}" for p in PHASES) + tuple(
        f"u_{p}[{k}]" for k in range(1, n + 1) for p in PHASES)


def converter_ports(domain: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(inputs, outputs) of a converter in the domain; the monitors are the same in both."""
    if domain == "emt":
        return EMT_CONVERTER_INPUTS, EMT_CONVERTER_OUTPUTS
    return CONVERTER_INPUTS, CONVERTER_OUTPUTS
