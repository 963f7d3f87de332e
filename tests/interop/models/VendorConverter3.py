from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32
from pythonfmu3.unit import Unit

from converter_core import INPUTS, OUTPUTS, PARAMETERS, UNITS, ConverterCore


class VendorConverter3(Fmi3Slave):
    """The vendor converter as an FMI 3.0 co-simulation FMU."""
    author = "GridSync tests"
    description = "Vendor-style SRF-PLL converter in SI units (FMI 3.0)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        core = self.core = ConverterCore()
        self.time = 0.0
        # FMI 3.0 unit definitions (SI base units), which its FMI 2.0 twin does not declare
        self.register_units([Unit("V", kg=1, m=2, s=-3, A=-1), Unit("A", A=1), Unit("Hz", s=-1),
                             Unit("rad", rad=1)])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))

        def prop(name):
            return dict(getter=lambda: getattr(core, name), setter=lambda v: setattr(core, name, v))
        for name in PARAMETERS:
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.tunable, start=getattr(core, name),
                                           unit=UNITS.get(name), **prop(name)))
        self.register_variable(Int32("sync_method", causality=Fmi3Causality.parameter,
                                     variability=Fmi3Variability.tunable, start=0, **prop("sync_method")))
        for name in INPUTS:
            self.register_variable(Float64(name, causality=Fmi3Causality.input,
                                           start=getattr(core, name), unit=UNITS.get(name),
                                           **prop(name)))
        for name in OUTPUTS:
            self.register_variable(Float64(name, causality=Fmi3Causality.output,
                                           unit=UNITS.get(name), getter=lambda n=name: getattr(core, n)))

    def exit_initialization_mode(self):
        self.core.start()

    def do_step(self, current_time, step_size):
        self.core.step(step_size)
        return True
