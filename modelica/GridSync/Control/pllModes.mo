within GridSync.Control;
function pllModes "The synchronization methods' modifications of the SRF-PLL: which of its paths are frozen during ride-through, and the FFC feed-forward (the model applies them to its own PLL update: integrated by the solver in the phasor VSC, by forward Euler at the controller sample in EMT)"
  input Integer sync_method "Synchronization method 0..5";
  input Boolean in_frt "Fault ride-through active";
  input Boolean ffc_active "Method 5: the FFC feed-forward is applied";
  input Real a_est "Method 5: offset estimate (p.u.)";
  output Boolean freeze_i "PLL integrator frozen (methods 1 and 2 in ride-through)";
  output Boolean freeze_p "PLL proportional path removed, the frequency held (method 1 in ride-through)";
  output Real uq_ff "Subtracted from u_q at the PLL input: a_est while the feed-forward is applied, else 0 (p.u.)";
algorithm
  freeze_i := in_frt and (sync_method == 1 or sync_method == 2);
  freeze_p := in_frt and sync_method == 1;
  uq_ff := if ffc_active then a_est else 0.0;
end pllModes;
