within GridSync;
package Control "Converter control both domains share, as functions called at each controller sample: current references with fault ride-through and the rating, the ride-through state machine, the PLL's synchronization-method modifications, the FFC-PLL's offset estimation"
  annotation(Documentation(info="<html>
<p>GridSync.VSC (phasor) and GridSync.EMT.VSC call the same functions; what differs per domain
(how the PLL integrator is integrated, which voltage magnitude the ride-through reads, the EMT
FFC trigger) is written in the models or in a function named for its domain. See
modelica/README.md, section 'Converter control: written once'.</p>
</html>"));
end Control;
