"""The paper's Case A and Case B as `PowerSystem`s built by hand from DESIGN section 2's data."""
from __future__ import annotations

from harness.powersystem import ConverterData, Fault, GridData, PowerSystem

LINE_OHM_PER_KM = 0.1153 + 0.3299j
KV = 35.0
ZG = 0.1 + 0.3j
PAPER_FAULT = Fault(start=0.2, clear=0.7, residual=0.05)


def case_a(sync_method: int = 0, **parameters) -> PowerSystem:
    """One 2 MW VSC, system base 2 MVA: Zt 0.002 + j0.05, 5 km line, 1 p.u. -> -j1 p.u."""
    z_base = KV**2 / 2.0
    return PowerSystem(
        s_base_mva=2.0, f_nom=50.0, grid=GridData(1.0, ZG, PAPER_FAULT),
        bus_parent=(0,), zb=(5 * LINE_OHM_PER_KM / z_base,), conv_bus=(1,), zt=(0.002 + 0.05j,),
        converters=(ConverterData("vsc1", 1.0 + 0j, -1.0j, sync_method=sync_method,
                                  parameters=dict(parameters)),))


def case_b(sync_method: int = 0, **parameters) -> PowerSystem:
    """Two 2 MW VSCs on one branch, system base 4 MVA: 5 km to node 1, 50 km on to node 2."""
    z_base = KV**2 / 4.0
    # each converter is rated 2 MW = 0.5 p.u. on the 4 MVA base
    params = {"I_max": 0.5, **parameters}
    return PowerSystem(
        s_base_mva=4.0, f_nom=50.0, grid=GridData(1.0, ZG, PAPER_FAULT),
        bus_parent=(0, 1), conv_bus=(1, 2), zb=(5 * LINE_OHM_PER_KM / z_base, 50 * LINE_OHM_PER_KM / z_base),
        zt=(0.004 + 0.1j, 0.004 + 0.1j),
        converters=(ConverterData("vsc1", 0.5 + 0j, -0.5j, sync_method=sync_method,
                                  parameters=dict(params)),
                    ConverterData("vsc2", 0.5 + 0j, -0.5j, sync_method=sync_method,
                                  parameters=dict(params))))
