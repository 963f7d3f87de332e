"""A test bench for the EMT FMUs without the scenario front end: the paper's Case A (EMT.Grid,
EMT.CollectorNetwork N1, EMT.VSC) wired for the master and started in its phasor steady state.

The steady state is solved here from the same circuit the FMUs integrate (source R + (L || (R_p + C_p)),
GCP capacitance, R-L line, bus and terminal shunt capacitances with their damping resistances,
R-L transformer) with the converter current at its normal reference in the frame of its
terminal voltage (u_q = 0).
"""
from __future__ import annotations

import cmath
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.master.engine import Master
from harness.master.system import Component, Connection, Options, System

REPO = Path(__file__).resolve().parents[2]
FMUS = REPO / "fmus"
H = 5e-6                                         # the EMT communication step (the paper's)
W_B = 2 * cmath.pi * 50.0

#: paper Case A on the 2 MVA base: 5 km line at 35 kV (0.1153 + j0.3299 ohm/km), transformer
Z_LINE_A = 5 * complex(0.1153, 0.3299) / (35.0 ** 2 / 2.0)
Z_TR_A = complex(0.002, 0.05)

#: the FMU defaults the steady state must agree with (modelica/GridSync/EMT)
GRID_DEFAULTS = dict(R=0.1, X=0.3, R_p=30.0, X_p=300.0, B_gcp=0.001, U_pre=1.0)
NET_DEFAULTS = dict(Bb=0.001, Bt=0.001, Rdb=5.0, Rdt=5.0)


def source_impedance(g: dict) -> complex:
    """The EMT Grid's source branch at f_nom: R + j X || (R_p - j X_p)."""
    zd = complex(g["R_p"], -g["X_p"])
    return g["R"] + 1j * g["X"] * zd / (zd + 1j * g["X"])


def shunt(b: float, rd: float) -> complex:
    """Admittance of a shunt capacitance of susceptance b in series with rd."""
    return 0j if b == 0 else 1.0 / (rd + 1.0 / (1j * b))


@dataclass
class CaseA:
    grid: dict = field(default_factory=dict)     # EMT.Grid parameters (besides the steady state)
    vsc: dict = field(default_factory=dict)      # EMT.VSC parameters (besides delta0)
    net: dict = field(default_factory=dict)      # EMT.CollectorNetwork parameters

    def steady_state(self) -> dict[str, complex | float]:
        g = {**GRID_DEFAULTS, **self.grid}
        n = {**NET_DEFAULTS, **self.net}
        zs = source_impedance(g)
        zb, zt = Z_LINE_A, Z_TR_A
        ybus, yterm = shunt(n["Bb"], n["Rdb"]), shunt(n["Bt"], n["Rdt"])
        i_dq = complex(self.vsc.get("id_normal", 1.0), self.vsc.get("iq_normal", 0.0))
        y = np.array([[1 / zs + 1j * g["B_gcp"] + 1 / zb, -1 / zb, 0],
                      [-1 / zb, 1 / zb + ybus + 1 / zt, -1 / zt],
                      [0, -1 / zt, 1 / zt + yterm]])
        delta = 0.0
        for _ in range(100):                      # u_q = 0: the current in the frame of u_t
            i_conv = i_dq * cmath.exp(1j * delta)
            u0, ub, ut = np.linalg.solve(y, np.array([g["U_pre"] / zs, 0, i_conv]))
            if abs(cmath.phase(ut) - delta) < 1e-15:
                break
            delta = cmath.phase(ut)
        it = i_conv - yterm * ut
        ib = it - ybus * ub
        ig = ib - 1j * g["B_gcp"] * u0
        return dict(u0=u0, ub=ub, ut=ut, it=it, ib=ib, ig=ig, i=i_conv, delta=delta)

    def system(self, stop: float, outputs: tuple[str, ...] = (), interval: float | None = 1e-4,
               network_fmu: Path = FMUS / "EMT_CollectorNetwork_N1.fmu") -> System:
        s = self.steady_state()
        grid = dict(self.grid, u_init_re=s["u0"].real, u_init_im=s["u0"].imag,
                    ig_init_re=s["ig"].real, ig_init_im=s["ig"].imag)
        net = {"ub_init_re[1]": s["ub"].real, "ub_init_im[1]": s["ub"].imag,
               "ib_init_re[1]": s["ib"].real, "ib_init_im[1]": s["ib"].imag,
               "u_init_re[1]": s["ut"].real, "u_init_im[1]": s["ut"].imag,
               "it_init_re[1]": s["it"].real, "it_init_im[1]": s["it"].imag,
               "u0_init_re": s["u0"].real, "u0_init_im": s["u0"].imag}
        for key, value in self.net.items():
            net[key if "[" in key else f"{key}[1]"] = value
        vsc = dict(self.vsc, delta0=s["delta"])
        comps = (Component("grid", FMUS / "EMT_Grid.fmu", grid),
                 Component("net", network_fmu, net),
                 Component("vsc", FMUS / "EMT_VSC.fmu", vsc))
        conns = []
        for p in "abc":
            conns += [Connection(f"vsc.i_{p}", f"net.i_{p}[1]"), Connection(f"net.i0_{p}", f"grid.i_{p}"),
                      Connection(f"grid.u_{p}", f"net.u0_{p}"), Connection(f"net.u_{p}[1]", f"vsc.u_{p}")]
        return System(comps, tuple(conns), (),
                      Options(stop=stop, step=H, initialization="none", input_extrapolation="hold",
                              output_interval=interval, outputs=outputs))


class Rows:
    """A recorder keeping every row; `col(name)` is one recorded variable."""

    def __init__(self):
        self.names, self.times, self.rows = [], [], []

    def open(self, names):
        self.names = list(names)

    def write(self, t, row):
        self.times.append(t)
        self.rows.append(np.array(row, copy=True))

    def close(self):
        pass

    def col(self, name: str) -> np.ndarray:
        return np.array([r[self.names.index(name)] for r in self.rows])

    @property
    def t(self) -> np.ndarray:
        return np.array(self.times)


def run(system: System) -> Rows:
    rows = Rows()
    Master(system).run(rows)
    return rows


VSC_MONITORS = tuple(f"vsc.{n}" for n in ("delta", "f_pll", "u_d", "u_q", "u_mag", "i_d", "i_q", "frt",
                                           "a_hat", "ffc_on"))
