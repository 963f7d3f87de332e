from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

from converter_core import INPUTS, OUTPUTS, PARAMETERS, ConverterCore


class VendorConverter2(Fmi2Slave):
    """The vendor converter as an FMI 2.0 co-simulation FMU."""
    author = "GridSync tests"
    description = "Vendor-style SRF-PLL converter in SI units (FMI 2.0)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        core = self.core = ConverterCore()

        def prop(name):
            return dict(getter=lambda: getattr(core, name), setter=lambda v: setattr(core, name, v))
        for name in PARAMETERS:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, **prop(name)))
        self.register_variable(Integer("sync_method", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable, **prop("sync_method")))
        for name in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input, **prop(name)))
        for name in OUTPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=lambda n=name: getattr(core, n)))

    def exit_initialization_mode(self):
        self.core.start()

    def do_step(self, current_time, step_size):
        self.core.step(step_size)
        return True
