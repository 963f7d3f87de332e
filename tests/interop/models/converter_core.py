"""A vendor-style grid-following converter in SI units, packaged by the tests twice: as an FMI 2.0
FMU (pythonfmu) and as an FMI 3.0 FMU (pythonfmu3). The two wrappers share this core, so any
difference between their runs comes from the FMI plumbing alone.

SRF-PLL (DESIGN section 2) on the terminal voltage, ideal current control, fault ride-through with
hysteresis on |u| sampled at each communication point; phasors are amplitude-invariant peak values
(V, A) with the bases V_base and I_base.
"""
import math


class ConverterCore:
    def __init__(self):
        self.V_base = 563.38          # V
        self.I_base = 2366.5          # A
        self.kp = 150.0
        self.ki = 2500.0
        self.f_nom = 50.0
        self.delta0 = 0.0
        self.id_normal = 1.0
        self.iq_normal = 0.0
        self.id_fault = 0.0
        self.iq_fault = -1.0
        self.u_frt_enter = 0.9
        self.u_frt_exit = 0.92
        self.sync_method = 0          # SRF-PLL only: the vendor has no synchronization method
        self.Vt_re = 563.38
        self.Vt_im = 0.0
        self._delta = None            # PLL angle (rad); delta0 until initialization ends
        self._x = 0.0                 # PLL integrator (rad/s)
        self._frt = False

    # --- lazily evaluated outputs (FMI: outputs follow the current inputs and states) ---
    @property
    def delta(self):
        return self.delta0 if self._delta is None else self._delta

    def _uq(self, delta):
        u_re, u_im = self.Vt_re / self.V_base, self.Vt_im / self.V_base
        return -u_re * math.sin(delta) + u_im * math.cos(delta)

    @property
    def u_q(self):
        return self._uq(self.delta)

    @property
    def f_pll(self):
        return self.f_nom + (self.kp * self.u_q + self._x) / (2 * math.pi)

    def _currents(self):
        i_d, i_q = (self.id_fault, self.iq_fault) if self._frt else (self.id_normal, self.iq_normal)
        c, s = math.cos(self.delta), math.sin(self.delta)
        return (i_d * c - i_q * s) * self.I_base, (i_d * s + i_q * c) * self.I_base

    @property
    def I_re(self):
        return self._currents()[0]

    @property
    def I_im(self):
        return self._currents()[1]

    # --- lifecycle ---
    def start(self):
        if self.sync_method != 0:
            raise ValueError(f"sync_method {self.sync_method}: this converter has the SRF-PLL only (0)")
        self._delta, self._x = self.delta0, 0.0

    def step(self, h):
        u = math.hypot(self.Vt_re, self.Vt_im) / self.V_base
        if not self._frt and u < self.u_frt_enter:
            self._frt = True
        elif self._frt and u > self.u_frt_exit:
            self._frt = False
        n = max(1, math.ceil(h / 25e-6 - 1e-9))        # RK4 sub-steps of at most 25 us
        dt = h / n
        d, x = self._delta, self._x
        for _ in range(n):
            def f(d_, x_):
                uq = self._uq(d_)
                return self.kp * uq + x_, self.ki * uq
            k1 = f(d, x)
            k2 = f(d + dt / 2 * k1[0], x + dt / 2 * k1[1])
            k3 = f(d + dt / 2 * k2[0], x + dt / 2 * k2[1])
            k4 = f(d + dt * k3[0], x + dt * k3[1])
            d += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            x += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        self._delta, self._x = d, x


PARAMETERS = ("V_base", "I_base", "kp", "ki", "f_nom", "delta0", "id_normal", "iq_normal",
              "id_fault", "iq_fault", "u_frt_enter", "u_frt_exit")
INPUTS = ("Vt_re", "Vt_im")
OUTPUTS = ("I_re", "I_im", "f_pll", "u_q")
UNITS = {"V_base": "V", "I_base": "A", "Vt_re": "V", "Vt_im": "V", "I_re": "A", "I_im": "A",
         "f_pll": "Hz", "f_nom": "Hz", "delta0": "rad"}
