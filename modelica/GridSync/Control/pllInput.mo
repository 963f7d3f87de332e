within GridSync.Control;
function pllInput "SRF-PLL with the synchronization methods' modifications: its frequency deviation and the input of its integrator (the model integrates it: continuously in the phasor VSC, by forward Euler at the controller sample in EMT)"
  input Integer sync_method "Synchronization method 0..5";
  input Boolean in_frt "Fault ride-through active";
  input Boolean ffc_active "Method 5: the FFC feed-forward is applied";
  input Real a_est "Method 5: offset estimate (p.u.)";
  input Real u_q "Terminal voltage, q component in the PLL frame (p.u.)";
  input Real x "PLL integrator (rad/s)";
  input Real kp "PLL proportional gain (rad/s per p.u.)";
  output Real w "Frequency deviation kp*uq_pll + x (rad/s); x alone while the proportional path is removed (method 1 in ride-through)";
  output Real uq_i "Input of the integrator: uq_pll = u_q minus the FFC feed-forward; 0 while the integrator is frozen (methods 1 and 2 in ride-through)";
protected
  Boolean freeze_i "PLL integrator frozen";
  Boolean freeze_p "PLL proportional path removed (frequency held)";
  Real uq_pll "u_q minus the FFC feed-forward (p.u.)";
algorithm
  freeze_i := in_frt and (sync_method == 1 or sync_method == 2);
  freeze_p := in_frt and sync_method == 1;
  uq_pll := u_q - (if ffc_active then a_est else 0.0);
  w := if freeze_p then x else kp*uq_pll + x;
  uq_i := if freeze_i then 0.0 else uq_pll;
end pllInput;
