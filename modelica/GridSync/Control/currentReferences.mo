within GridSync.Control;
function currentReferences "Current references at a controller sample: the normal ones, or during fault ride-through the fault currents (fixed or K-factor reactive current) modified by methods 3 and 4 and rated with reactive priority"
  input Boolean in_frt "Fault ride-through active (this sample)";
  input Integer sync_method "Synchronization method 0..5";
  input Real u_mag "Voltage magnitude the K-factor reads (p.u.)";
  input Real df_abs "|f_pll - f_nom| (Hz), method 4";
  input Real id_add_pre "Method 4: the active current raise at the last sample (p.u.)";
  input Real id_n "Active current reference in normal operation, rated (p.u.)";
  input Real iq_n "Reactive current reference in normal operation, rated (p.u.)";
  input Real id_fault "Active current reference during fault ride-through (p.u.)";
  input Real iq_fault "Reactive current reference during fault ride-through without the K-factor (p.u.)";
  input Boolean use_K_factor "true: iq = -K*(1 - u_mag) during fault ride-through";
  input Real K "K-factor (p.u. current per p.u. voltage dip)";
  input Real I_max "Current rating (p.u.)";
  input Real phi_z "Method 3: assumed angle of the impedance to the grid (rad)";
  input Real k_f "Method 4: active current raise per Hz of frequency deviation (p.u./Hz)";
  input Real id_add_max "Method 4: limit of the raise (p.u.)";
  input Boolean af_hold "Method 4: the raise holds its largest value since ride-through started";
  output Real id_ref "Active current reference (p.u.)";
  output Real iq_ref "Reactive current reference (p.u.)";
  output Real id_add "Method 4: the active current raise (p.u.; 0 outside ride-through and for the other methods)";
protected
  Real iq_flt "Fault reactive current before the method and the rating";
  Real i_f "Method 3: fault current magnitude";
  Real id0 "Fault active current before the rating";
  Real iq0 "Fault reactive current before the rating";
  Real iqf "Fault reactive current after the rating";
algorithm
  iq_flt := if use_K_factor then -K*(1 - u_mag) else iq_fault;
  i_f := min(sqrt(id_fault*id_fault + iq_flt*iq_flt), I_max);
  id_add := if in_frt and sync_method == 4 then (if af_hold then max(id_add_pre, min(k_f*df_abs, id_add_max)) else min(k_f*df_abs, id_add_max)) else 0.0;
  id0 := if sync_method == 3 then i_f*cos(phi_z) else id_fault + id_add;
  iq0 := if sync_method == 3 then -i_f*sin(phi_z) else iq_flt;
  iqf := priorityCurrent(iq0, I_max);
  id_ref := if in_frt then remainingCurrent(iqf, id0, I_max) else id_n;
  iq_ref := if in_frt then iqf else iq_n;
end currentReferences;
