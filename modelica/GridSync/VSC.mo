within GridSync;
model VSC "Grid-following converter: SRF-PLL, first-order current control, sampled fault ride-through and synchronization method"
  // PLL
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency (the grid frame rotates at 2*pi*f_nom)";
  parameter Real kp(unit = "rad/s") = 150 "PLL proportional gain (rad/s per p.u. of u_q)";
  parameter Real ki(unit = "rad/s2") = 2500 "PLL integral gain (rad/s2 per p.u. of u_q)";
  parameter Real delta0(unit = "rad") = 0 "Initial PLL angle (lead of the PLL frame over the grid frame); the angle of the terminal voltage for a start at rest";
  parameter Real x0(unit = "rad/s") = 0 "Initial PLL integrator state; 2*pi*df for a start at rest on a grid with frequency offset df";
  // current control
  parameter Real Tc(unit = "s", min = 0) = 0.24e-3 "Time constant of the first-order current-control lag (0 = ideal: currents follow their references at each controller sample)";
  parameter Real I_max(unit = "1", min = 0) = 1.2 "Current rating: limit of the current reference magnitude (p.u.)";
  parameter Real id_normal(unit = "1") = 1.0 "Active current reference in normal operation (p.u.)";
  parameter Real iq_normal(unit = "1") = 0.0 "Reactive current reference in normal operation (p.u.; negative = reactive power injection)";
  parameter Real id_fault(unit = "1") = 0.0 "Active current reference during fault ride-through (p.u.)";
  parameter Real iq_fault(unit = "1") = -1.0 "Reactive current reference during fault ride-through when use_K_factor = false (p.u.)";
  parameter Boolean use_K_factor = false "true: reactive current during fault ride-through iq = -K*(1 - u_mag) instead of iq_fault";
  parameter Real K(unit = "1") = 2.0 "K-factor of the reactive current (p.u. current per p.u. voltage dip)";
  // fault ride-through
  parameter Real Ts(unit = "s") = 1e-4 "Sample period of the controller (fault ride-through, references, synchronization method)";
  parameter Real u_frt_enter(unit = "1") = 0.9 "Fault ride-through starts at a sample with u_mag below this (p.u.)";
  parameter Real u_frt_exit(unit = "1") = 0.92 "Fault ride-through ends once u_mag has stayed above this for t_hold (p.u.)";
  parameter Real t_hold(unit = "s", min = 0) = 0.01 "Time u_mag must stay above u_frt_exit before fault ride-through ends";
  // synchronization method during fault ride-through
  parameter Integer sync_method(min = 0, max = 5) = 0 "0 SRF-PLL, 1 PLL freezing, 2 variable-structure PLL, 3 adaptive current injection, 4 PLL-frequency-based active current, 5 FFC-PLL";
  parameter Real phi_z(unit = "rad") = 1.2490457723982544 "Method 3: assumed angle of the impedance to the grid; I = |I_fault|*exp(-j*phi_z) in the PLL frame";
  parameter Real k_f(unit = "1/Hz") = 0.1 "Method 4: active current raise per Hz of PLL frequency deviation (p.u./Hz)";
  parameter Real id_add_max(unit = "1") = 0.3 "Method 4: limit of the active current raise (p.u.)";
  parameter Boolean af_hold = true "Method 4: true: the raise holds its largest value since fault ride-through started; false: proportional to the present deviation";
  parameter Real ffc_dz(unit = "Hz") = 1.0 "Method 5: dead zone of |f_pll - f_nom| that starts the offset estimation";
  parameter Real ffc_t_arm(unit = "s") = 0.01 "Method 5: time after fault ride-through starts before the estimation may start (lets the currents settle)";
  parameter Real ffc_window(unit = "rad") = 6.283185307179586 "Method 5: PLL angle slip over which the max and min of u_q are tracked";
  input Real u_re(start = 1) "Terminal voltage, real part (p.u., grid frame)";
  input Real u_im(start = 0) "Terminal voltage, imaginary part (p.u., grid frame)";
  output Real i_re "Injected current, real part (p.u., grid frame)";
  output Real i_im "Injected current, imaginary part (p.u., grid frame)";
  output Real f_pll(unit = "Hz") "PLL frequency";
  output Real delta(unit = "rad") "PLL angle: lead of the PLL frame over the grid frame (not wrapped)";
  output Real u_d "Terminal voltage, d component in the PLL frame (p.u.)";
  output Real u_q "Terminal voltage, q component in the PLL frame (p.u.)";
  output Real u_mag "Terminal voltage magnitude (p.u.)";
  output Real i_d "Current, d component in the PLL frame (p.u.)";
  output Real i_q "Current, q component in the PLL frame (p.u.)";
  output Real frt "1 during fault ride-through, else 0";
  output Real a_hat "FFC-PLL estimate of the offset term of u_q (p.u.; the last estimate is kept)";
  output Real ffc_on "1 while the FFC-PLL feed-forward is applied, else 0";
protected
  constant Real pi = 3.14159265358979323846;
  // the rating of Control.priorityCurrent and Control.remainingCurrent, written out: parameter
  // bindings are evaluated at export and cannot call functions
  parameter Real id_n(unit = "1") = max(-I_max, min(I_max, id_normal)) "Active current reference in normal operation after the rating (active priority)";
  parameter Real iq_n(unit = "1") = max(-sqrt(max(I_max*I_max - id_n*id_n, 0.0)), min(sqrt(max(I_max*I_max - id_n*id_n, 0.0)), iq_normal)) "Reactive current reference in normal operation after the rating";
  Real x(unit = "rad/s") "PLL integrator";
  Real w(unit = "rad/s") "PLL frequency deviation w_b*dw";
  Real uq_pll "PLL input: u_q minus the FFC feed-forward (p.u.)";
  Real lag "exp(-(time - t_s)/Tc): what is left of the current step since the last sample";
  // sampled controller
  discrete Real id_ref(unit = "1") "Active current reference (p.u.)";
  discrete Real iq_ref(unit = "1") "Reactive current reference (p.u.)";
  discrete Real id_s(unit = "1", start = 0) "Active current at the last sample (p.u.)";
  discrete Real iq_s(unit = "1", start = 0) "Reactive current at the last sample (p.u.)";
  discrete Real t_s(unit = "s", start = 0) "Time of the last sample";
  Boolean in_frt(start = false) "Fault ride-through active";
  Boolean recovering(start = false) "In fault ride-through with u_mag above u_frt_exit since t_rec";
  discrete Real t_rec(unit = "s", start = 0) "Time u_mag rose above u_frt_exit";
  discrete Real t_frt(unit = "s", start = 0) "Time fault ride-through started";
  discrete Real df_abs(unit = "Hz", start = 0) "|f_pll - f_nom| at the sample";
  discrete Real id_add(unit = "1", start = 0) "Method 4: active current raise (p.u.)";
  Boolean ffc_start(start = false) "Method 5: tracking starts at this sample";
  Boolean ffc_track(start = false) "Method 5: tracking the extrema of u_q";
  Boolean ffc_done(start = false) "Method 5: the slip window is complete at this sample";
  Boolean ffc_active(start = false) "Method 5: feed-forward applied";
  discrete Real delta_ref(unit = "rad", start = 0) "Method 5: PLL angle when tracking started";
  discrete Real uq_max(unit = "1", start = 0) "Method 5: largest u_q while tracking (p.u.)";
  discrete Real uq_min(unit = "1", start = 0) "Method 5: smallest u_q while tracking (p.u.)";
  discrete Real a_est(unit = "1", start = 0) "Method 5: offset estimate (p.u.)";
  Boolean freeze_i(start = false) "PLL integrator frozen";
  Boolean freeze_p(start = false) "PLL proportional path removed (frequency held)";
  discrete Real uq_ff(unit = "1", start = 0) "FFC feed-forward subtracted from u_q (p.u.)";
initial equation
  delta = delta0;
  x = x0;
  id_ref = id_n;
  iq_ref = iq_n;
  id_s = id_n;
  iq_s = iq_n;
equation
  assert(Ts > 0, "VSC: the controller sample period Ts must be > 0");
  assert(I_max > 0, "VSC: the current rating I_max must be > 0");
  assert(u_frt_exit >= u_frt_enter, "VSC: u_frt_exit must be >= u_frt_enter (hysteresis)");
  // terminal voltage in the PLL frame
  u_d = u_re*cos(delta) + u_im*sin(delta);
  u_q = -u_re*sin(delta) + u_im*cos(delta);
  u_mag = sqrt(u_re*u_re + u_im*u_im);
  // SRF-PLL integrated by the solver, with the synchronization methods' modifications set at
  // the sample (Control.pllModes)
  uq_pll = u_q - uq_ff;
  w = if freeze_p then x else kp*uq_pll + x;
  der(x) = if freeze_i then 0.0 else ki*uq_pll;
  der(delta) = w;
  f_pll = f_nom + w/(2*pi);
  // FFC-PLL: reset the PI integrator when the feed-forward switches on
  when ffc_active then
    reinit(x, 0.0);
  end when;
  // current control: first-order lag in the PLL frame, solved exactly (the references are
  // constant between samples), so any Tc >= 0 is exact and never stiff for the RK4 substeps
  lag = if Tc > 0 then exp(-(time - t_s)/Tc) else 0.0;
  i_d = id_ref + (id_s - id_ref)*lag;
  i_q = iq_ref + (iq_s - iq_ref)*lag;
  i_re = i_d*cos(delta) - i_q*sin(delta);
  i_im = i_d*sin(delta) + i_q*cos(delta);
  // monitors
  frt = if in_frt then 1.0 else 0.0;
  ffc_on = if ffc_active then 1.0 else 0.0;
  a_hat = a_est;
algorithm
  // the sampled controller, with the functions the EMT VSC calls too (GridSync.Control)
  when sample(0, Ts) then
    // the lag restarts from the currents just before this sample
    id_s := i_d;
    iq_s := i_q;
    t_s := time;
    (in_frt, recovering, t_rec, t_frt) := Control.rideThrough(in_frt, recovering, t_rec, t_frt, u_mag, time, u_frt_enter, u_frt_exit, t_hold, Ts);
    df_abs := abs(f_pll - f_nom);
    (id_ref, iq_ref, id_add) := Control.currentReferences(in_frt, sync_method, u_mag, df_abs, id_add, id_n, iq_n, id_fault, iq_fault, use_K_factor, K, I_max, phi_z, k_f, id_add_max, af_hold);
    // FFC-PLL: armed ffc_t_arm after ride-through starts, started by |f_pll - f_nom| above
    // the dead zone at a sample
    if in_frt and sync_method == 5 then
      ffc_start := not ffc_active and not ffc_track and time - t_frt >= ffc_t_arm - 0.5*Ts and df_abs > ffc_dz;
      (ffc_track, ffc_done, delta_ref, uq_max, uq_min, a_est) := Control.ffcWindow(ffc_track, ffc_start, delta_ref, uq_max, uq_min, a_est, delta, u_q, ffc_window);
      ffc_active := ffc_active or ffc_done;
    else
      ffc_start := false;
      ffc_done := false;
      ffc_track := false;
      ffc_active := false;
    end if;
    (freeze_i, freeze_p, uq_ff) := Control.pllModes(sync_method, in_frt, ffc_active, a_est);
  end when;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-4), __GridSync(maxStep = 5e-5));
end VSC;
