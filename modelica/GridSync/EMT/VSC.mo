within GridSync.EMT;
model VSC "Averaged three-phase grid-following converter behind an L filter: sampled SRF-PLL, dq current PI with voltage feed-forward and decoupling, fault ride-through and the six synchronization methods"
  // PLL
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency (the grid frame rotates at 2*pi*f_nom)";
  parameter Real kp(unit = "rad/s") = 150 "PLL proportional gain (rad/s per p.u. of u_q)";
  parameter Real ki(unit = "rad/s2") = 2500 "PLL integral gain (rad/s2 per p.u. of u_q)";
  parameter Real delta0(unit = "rad") = 0 "Initial PLL angle (lead of the PLL frame over the grid frame); the angle of the terminal voltage for a start at rest";
  parameter Real x0(unit = "rad/s") = 0 "Initial PLL integrator state; 2*pi*df for a start at rest on a grid with frequency offset df";
  // current control
  parameter Real Tc(unit = "s", min = 0) = 0.24e-3 "Not used in EMT (the phasor VSC's current lag; here the current loop kp_i + ki_i/s on the filter L_f sets it: X_f/(w_b kp_i) = 0.24 ms)";
  parameter Real I_max(unit = "1", min = 0) = 1.2 "Current rating: limit of the current reference magnitude (p.u.)";
  parameter Real id_normal(unit = "1") = 1.0 "Active current reference in normal operation (p.u.)";
  parameter Real iq_normal(unit = "1") = 0.0 "Reactive current reference in normal operation (p.u.; negative = reactive power injection)";
  parameter Real id_fault(unit = "1") = 0.0 "Active current reference during fault ride-through (p.u.)";
  parameter Real iq_fault(unit = "1") = -1.0 "Reactive current reference during fault ride-through when use_K_factor = false (p.u.)";
  parameter Boolean use_K_factor = false "true: reactive current during fault ride-through iq = -K*(1 - u_mag) instead of iq_fault";
  parameter Real K(unit = "1") = 2.0 "K-factor of the reactive current (p.u. current per p.u. voltage dip)";
  // fault ride-through
  parameter Real Ts(unit = "s") = 5e-6 "Sample period of the controller (PLL, current loop, fault ride-through, synchronization method) and of the filter update";
  parameter Real u_frt_enter(unit = "1") = 0.9 "Fault ride-through starts at a sample with u_mag below this (p.u.)";
  parameter Real u_frt_exit(unit = "1") = 0.92 "Fault ride-through ends once u_mag has stayed above this for t_hold (p.u.)";
  parameter Real t_hold(unit = "s", min = 0) = 0.01 "Time u_mag must stay above u_frt_exit before fault ride-through ends";
  parameter Real T_frt(unit = "s", min = 0) = 2e-3 "EMT: time constant of the low-pass filter on u_mag that the fault ride-through thresholds and the K-factor read (the instantaneous u_mag carries the L di/dt kick of the current steps the ride-through itself commands)";
  // synchronization method during fault ride-through
  parameter Integer sync_method(min = 0, max = 5) = 0 "0 SRF-PLL, 1 PLL freezing, 2 variable-structure PLL, 3 adaptive current injection, 4 PLL-frequency-based active current, 5 FFC-PLL";
  parameter Real phi_z(unit = "rad") = 1.2490457723982544 "Method 3: assumed angle of the impedance to the grid; I = |I_fault|*exp(-j*phi_z) in the PLL frame";
  parameter Real k_f(unit = "1/Hz") = 0.1 "Method 4: active current raise per Hz of PLL frequency deviation (p.u./Hz)";
  parameter Real id_add_max(unit = "1") = 0.3 "Method 4: limit of the active current raise (p.u.)";
  parameter Boolean af_hold = true "Method 4: true: the raise holds its largest value since fault ride-through started; false: proportional to the present deviation";
  parameter Real ffc_dz(unit = "Hz") = 1.0 "Method 5: dead zone of |f_pll - f_nom| that starts the offset estimation";
  parameter Real ffc_t_arm(unit = "s") = 0.01 "Method 5: time after fault ride-through starts before the estimation may start (lets the currents settle)";
  parameter Real ffc_window(unit = "rad") = 6.283185307179586 "Method 5: PLL angle slip over which the max and min of u_q are tracked";
  parameter Real ffc_t_avg(unit = "s") = 0.01 "Method 5 (EMT): the dead zone is tested on the PLL frequency averaged over consecutive windows of this length from the arm time, and the estimation starts when two windows in a row exceed it without decaying (1/(2 f_nom) cancels the 100 Hz ripple of an unbalanced fault; Ts: the instantaneous frequency)";
  // PLL input
  parameter Integer pll_input(min = 0, max = 1) = 0 "0: the SRF-PLL reads the measured voltage as it is (an unbalance is a 100 Hz ripple of u_q); 1: its positive sequence, from a DSOGI (two second-order generalized integrators on alpha and beta, tuned to f_nom); the controller's u_d, u_q, u_mag (PLL, fault ride-through, synchronization methods, monitors) are then those of the positive sequence";
  parameter Real k_sogi(unit = "1") = 1.4142135623730951 "pll_input = 1: damping gain of each SOGI (sqrt(2): its envelope settles with 2/(k_sogi w_b) = 4.5 ms)";
  // filter and current loop (Table I)
  parameter Real X_f(unit = "1") = 0.15 "Filter reactance L_f at f_nom (p.u., Table I)";
  parameter Real R_f(unit = "1", min = 0) = 0.005 "Filter resistance (p.u.)";
  parameter Real kp_i(unit = "1") = 2 "Current loop proportional gain (p.u. voltage per p.u. current, Table I)";
  parameter Real ki_i(unit = "1/s") = 10 "Current loop integral gain (p.u. voltage per p.u. current and second, Table I)";
  input Real u_a(start = 1) "Terminal voltage, phase a (p.u.)";
  input Real u_b(start = -0.5) "Terminal voltage, phase b (p.u.)";
  input Real u_c(start = -0.5) "Terminal voltage, phase c (p.u.)";
  output Real i_a "Filter current into the network, phase a (p.u.)";
  output Real i_b "Filter current into the network, phase b (p.u.)";
  output Real i_c "Filter current into the network, phase c (p.u.)";
  output Real f_pll(unit = "Hz") "PLL frequency (sampled)";
  output Real delta(unit = "rad") "PLL angle: theta_pll - w_b*time (not wrapped)";
  output Real u_d "Terminal voltage, d component in the PLL frame (p.u., sampled)";
  output Real u_q "Terminal voltage, q component in the PLL frame (p.u., sampled)";
  output Real u_mag "Terminal voltage magnitude sqrt(u_d^2 + u_q^2) (p.u., sampled)";
  output Real i_d "Current, d component in the PLL frame (p.u., sampled)";
  output Real i_q "Current, q component in the PLL frame (p.u., sampled)";
  output Real frt "1 during fault ride-through, else 0";
  output Real a_hat "FFC-PLL estimate of the offset term of u_q (p.u.; the last estimate is kept)";
  output Real ffc_on "1 while the FFC-PLL feed-forward is applied, else 0";
protected
  constant Real pi = 3.14159265358979323846;
  constant Real c3 = 0.86602540378443864676 "sin(2 pi/3)";
  parameter Real w_b(unit = "rad/s") = 2*pi*f_nom "Base angular frequency";
  // the rating of Control.priorityCurrent and Control.remainingCurrent, written out: parameter
  // bindings are evaluated at export and cannot call functions
  parameter Real id_n(unit = "1") = max(-I_max, min(I_max, id_normal)) "Active current reference in normal operation after the rating (active priority)";
  parameter Real iq_n(unit = "1") = max(-sqrt(max(I_max*I_max - id_n*id_n, 0.0)), min(sqrt(max(I_max*I_max - id_n*id_n, 0.0)), iq_normal)) "Reactive current reference in normal operation after the rating";
  parameter Real A_f = exp(-R_f*w_b*Ts/X_f) "Filter: current kept over one sample";
  parameter Real B_f = if R_f > 0 then (1 - A_f)/R_f else w_b*Ts/X_f "Filter: current per volt of held voltage over one sample";
  // DSOGI by the trapezoidal rule, tuned to the PLL's frequency w_b + w (an adaptive DSOGI-PLL:
  // while the PLL slips in a fault the converter's own share of the terminal voltage turns at
  // that frequency), prewarped so that at it the discrete filter is exact (v' = v, qv' = v a
  // quarter cycle late): v'' = w (k (v - v') - qv'), qv'' = w v'
  parameter Real hs0 = tan((w_b + x0)*Ts/2) "DSOGI: w Ts/2 of the prewarped w = (2/Ts) tan(w Ts/2) at the start";
  discrete Real ia(start = 0);
  discrete Real ib(start = 0);
  discrete Real ic(start = 0);
  discrete Real vc_a(start = 0) "Bridge voltage minus the terminal voltage (held), phase a";
  discrete Real vc_b(start = 0);
  discrete Real vc_c(start = 0);
  discrete Real th "Park angle of the sample";
  discrete Real ca "cos(th)";
  discrete Real sa "sin(th)";
  discrete Real cb "cos(th - 2 pi/3)";
  discrete Real sb "sin(th - 2 pi/3)";
  discrete Real cc "cos(th + 2 pi/3)";
  discrete Real sc "sin(th + 2 pi/3)";
  discrete Real phi "PLL angle advanced over one sample";
  discrete Real cph "cos(phi)";
  discrete Real sph "sin(phi)";
  discrete Real umf(start = 1) "u_mag low-pass filtered with T_frt";
  discrete Real ud(start = 1);
  discrete Real uq(start = 0);
  discrete Real um(start = 1);
  discrete Real idm(start = 0);
  discrete Real iqm(start = 0);
  discrete Real dlt(start = 0) "PLL angle";
  discrete Real x(start = 0) "PLL integrator";
  discrete Real w(start = 0) "PLL frequency deviation (rad/s)";
  discrete Real fpll(start = 50);
  discrete Real uq_pll "PLL input: u_q minus the FFC feed-forward";
  discrete Real uq_ff(start = 0) "FFC feed-forward subtracted from u_q";
  discrete Boolean freeze_i(start = false) "PLL integrator frozen";
  discrete Boolean freeze_p(start = false) "PLL proportional path removed (frequency held)";
  discrete Real xd(start = 0) "Current loop integrator, d";
  discrete Real xq(start = 0) "Current loop integrator, q";
  discrete Real ed;
  discrete Real eq;
  discrete Real vd;
  discrete Real vq;
  discrete Real id_ref(start = 0);
  discrete Real iq_ref(start = 0);
  discrete Boolean in_frt(start = false);
  discrete Boolean recovering(start = false);
  discrete Real t_rec(start = 0);
  discrete Real t_frt(start = 0);
  discrete Real df_abs(start = 0);
  discrete Real id_add(start = 0);
  discrete Boolean ffc_track(start = false);
  discrete Boolean ffc_active(start = false);
  discrete Boolean ffc_trigger(start = false);
  discrete Boolean ffc_done(start = false) "Method 5: the slip window completed at this sample";
  discrete Real delta_ref(start = 0);
  discrete Real uq_max(start = 0);
  discrete Real uq_min(start = 0);
  discrete Real a_est(start = 0);
  discrete Real blk_t0(start = 0) "Method 5: start of the averaging window";
  discrete Real blk_d0(start = 0) "Method 5: PLL angle at the start of the averaging window";
  discrete Real f_avg(start = 0) "Method 5: |mean PLL frequency deviation| over the last complete window (Hz)";
  discrete Real f_prev(start = 0) "Method 5: f_avg of the window before";
  discrete Boolean armed(start = false);
  discrete Real v_al(start = 1) "alpha of the measured voltage";
  discrete Real v_be(start = 0) "beta of the measured voltage";
  discrete Real v_al0(start = 1) "alpha of the last sample's measured voltage";
  discrete Real v_be0(start = 0) "beta of the last sample's measured voltage";
  discrete Real sv_a(start = 1) "DSOGI alpha: v'";
  discrete Real sq_a(start = 0) "DSOGI alpha: qv'";
  discrete Real sv_b(start = 0) "DSOGI beta: v'";
  discrete Real sq_b(start = -1) "DSOGI beta: qv'";
  discrete Real s_old "DSOGI: v' before the update";
  discrete Real hs "DSOGI: tan((w_b + w) Ts/2), the prewarped w Ts/2";
  discrete Real ds "DSOGI: det(I - A Ts/2)";
  discrete Real F11 "DSOGI: (I - A Ts/2)^-1 (I + A Ts/2)";
  discrete Real F12;
  discrete Real F21;
  discrete Real F22;
  discrete Real G1 "DSOGI: (I - A Ts/2)^-1 B Ts/2, times the sum of the inputs at both ends";
  discrete Real G2;
  discrete Real p_al "alpha of the positive sequence";
  discrete Real p_be "beta of the positive sequence";
  discrete Real c1 "cos of the Park angle of the measured voltage";
  discrete Real s1 "sin of the Park angle of the measured voltage";
initial equation
  dlt = delta0;
  x = x0;
  w = x0;
  fpll = f_nom + x0/(2*pi);
  ia = id_n*cos(w_b*time + delta0) - iq_n*sin(w_b*time + delta0);
  ib = id_n*cos(w_b*time + delta0 - 2*pi/3) - iq_n*sin(w_b*time + delta0 - 2*pi/3);
  ic = id_n*cos(w_b*time + delta0 + 2*pi/3) - iq_n*sin(w_b*time + delta0 + 2*pi/3);
  // steady state of the filter: (R_f + j X_f) I, the current loop integrators at R_f I
  vc_a = (R_f*id_n - X_f*iq_n)*cos(w_b*time + delta0) - (R_f*iq_n + X_f*id_n)*sin(w_b*time + delta0);
  vc_b = (R_f*id_n - X_f*iq_n)*cos(w_b*time + delta0 - 2*pi/3) - (R_f*iq_n + X_f*id_n)*sin(w_b*time + delta0 - 2*pi/3);
  vc_c = (R_f*id_n - X_f*iq_n)*cos(w_b*time + delta0 + 2*pi/3) - (R_f*iq_n + X_f*id_n)*sin(w_b*time + delta0 + 2*pi/3);
  xd = R_f*id_n;
  xq = R_f*iq_n;
  id_ref = id_n;
  iq_ref = iq_n;
  idm = id_n;
  iqm = iq_n;
  ud = 2/3*(u_a*cos(w_b*time + delta0) + u_b*cos(w_b*time + delta0 - 2*pi/3) + u_c*cos(w_b*time + delta0 + 2*pi/3));
  uq = -2/3*(u_a*sin(w_b*time + delta0) + u_b*sin(w_b*time + delta0 - 2*pi/3) + u_c*sin(w_b*time + delta0 + 2*pi/3));
  um = sqrt(ud*ud + uq*uq);
  umf = um;
  // the DSOGI in the steady state of a balanced positive sequence: v' = v, qv'_alpha = v_beta,
  // qv'_beta = -v_alpha, one sample before the first (the input turned back by w Ts)
  v_al = (2*u_a - u_b - u_c)/3;
  v_be = (u_b - u_c)*2*c3/3;
  v_al0 = v_al*cos(2*hs0) + v_be*sin(2*hs0);
  v_be0 = v_be*cos(2*hs0) - v_al*sin(2*hs0);
  sv_a = v_al0;
  sq_a = v_be0;
  sv_b = v_be0;
  sq_b = -v_al0;
equation
  assert(Ts > 0, "EMT.VSC: the controller sample period Ts must be > 0");
  assert(I_max > 0, "EMT.VSC: the current rating I_max must be > 0");
  assert(X_f > 0, "EMT.VSC: the filter reactance X_f must be > 0");
  assert(ffc_t_avg > 0, "EMT.VSC: the FFC averaging window ffc_t_avg must be > 0 (Ts: no averaging)");
  assert(u_frt_exit >= u_frt_enter, "EMT.VSC: u_frt_exit must be >= u_frt_enter (hysteresis)");
  i_a = ia;
  i_b = ib;
  i_c = ic;
  f_pll = fpll;
  delta = dlt;
  u_d = ud;
  u_q = uq;
  u_mag = um;
  i_d = idm;
  i_q = iqm;
  frt = if in_frt then 1.0 else 0.0;
  ffc_on = if ffc_active then 1.0 else 0.0;
  a_hat = a_est;
algorithm
  when sample(0, Ts) then
    // filter: L_f di/dt = v - u - R_f i over the sample just ended, with the bridge voltage
    // v = u + vc (the feed-forward of the terminal voltage applied without delay, vc held)
    ia := A_f*ia + B_f*vc_a;
    ib := A_f*ib + B_f*vc_b;
    ic := A_f*ic + B_f*vc_c;
    // measurement in the PLL frame
    th := w_b*time + dlt;
    ca := cos(th);
    sa := sin(th);
    cb := -0.5*ca + c3*sa;
    sb := -0.5*sa - c3*ca;
    cc := -0.5*ca - c3*sa;
    sc := -0.5*sa + c3*ca;
    // the terminal voltage read now is the one of the last communication point, one sample
    // ago: its Park angle is the PLL's angle then, th - phi (phi = (w_b + w) Ts, 2e-3 rad: the
    // rotation by the first terms of its series is exact to 1e-12)
    phi := (w_b + w)*Ts;
    cph := 1 - phi*phi/2;
    sph := phi - phi*phi*phi/6;
    if pll_input == 1 then
      // positive sequence (DSOGI): v+_alpha = (v'_alpha - qv'_beta)/2, v+_beta = (qv'_alpha + v'_beta)/2
      v_al := (2*u_a - u_b - u_c)/3;
      v_be := (u_b - u_c)*2*c3/3;
      // tan(x) = x + x^3/3 + 2 x^5/15: at x = (w_b + w) Ts/2 = 8e-4 the next term is 1e-17
      hs := 0.5*(w_b + w)*Ts;
      hs := hs + hs*hs*hs/3;
      ds := 1 + k_sogi*hs + hs*hs;
      F11 := (1 - k_sogi*hs - hs*hs)/ds;
      F12 := -2*hs/ds;
      F21 := 2*hs/ds;
      F22 := (1 + k_sogi*hs - hs*hs)/ds;
      G1 := k_sogi*hs/ds;
      G2 := k_sogi*hs*hs/ds;
      s_old := sv_a;
      sv_a := F11*sv_a + F12*sq_a + G1*(v_al0 + v_al);
      sq_a := F21*s_old + F22*sq_a + G2*(v_al0 + v_al);
      s_old := sv_b;
      sv_b := F11*sv_b + F12*sq_b + G1*(v_be0 + v_be);
      sq_b := F21*s_old + F22*sq_b + G2*(v_be0 + v_be);
      v_al0 := v_al;
      v_be0 := v_be;
      p_al := 0.5*(sv_a - sq_b);
      p_be := 0.5*(sq_a + sv_b);
      c1 := ca*cph + sa*sph;
      s1 := sa*cph - ca*sph;
      ud := p_al*c1 + p_be*s1;
      uq := -p_al*s1 + p_be*c1;
    else
      ud := 2/3*(u_a*(ca*cph + sa*sph) + u_b*(cb*cph + sb*sph) + u_c*(cc*cph + sc*sph));
      uq := -2/3*(u_a*(sa*cph - ca*sph) + u_b*(sb*cph - cb*sph) + u_c*(sc*cph - cc*sph));
    end if;
    um := sqrt(ud*ud + uq*uq);
    umf := umf + Ts/(T_frt + Ts)*(um - umf);
    idm := 2/3*(ia*ca + ib*cb + ic*cc);
    iqm := -2/3*(ia*sa + ib*sb + ic*sc);
    // fault ride-through, current references, the FFC-PLL: the functions the phasor VSC calls
    // too (GridSync.Control). EMT: the thresholds and the K-factor read the magnitude filtered
    // with T_frt; the FFC is started by the averaged-frequency trigger with the arm time
    (in_frt, recovering, t_rec, t_frt) := Control.rideThrough(in_frt, recovering, t_rec, t_frt, umf, time, u_frt_enter, u_frt_exit, t_hold, Ts);
    df_abs := abs(fpll - f_nom);
    (id_ref, iq_ref, id_add) := Control.currentReferences(in_frt, sync_method, umf, df_abs, id_add, id_n, iq_n, id_fault, iq_fault, use_K_factor, K, I_max, phi_z, k_f, id_add_max, af_hold);
    if in_frt and sync_method == 5 then
      (ffc_trigger, armed, blk_t0, blk_d0, f_avg, f_prev) := Control.ffcAveragedTrigger(armed, blk_t0, blk_d0, f_avg, f_prev, not ffc_active and not ffc_track, time, t_frt, dlt, ffc_t_arm, ffc_t_avg, ffc_dz, Ts);
      (ffc_track, ffc_done, delta_ref, uq_max, uq_min, a_est) := Control.ffcWindow(ffc_track, ffc_trigger, delta_ref, uq_max, uq_min, a_est, dlt, uq, ffc_window);
      if ffc_done then
        ffc_active := true;
        x := 0;
      end if;
    else
      ffc_trigger := false;
      ffc_done := false;
      armed := false;
      ffc_track := false;
      ffc_active := false;
      f_avg := 0;
    end if;
    // current loop: PI on the dq error with decoupling (the frame turns at w_b + w)
    ed := id_ref - idm;
    eq := iq_ref - iqm;
    xd := xd + ki_i*Ts*ed;
    xq := xq + ki_i*Ts*eq;
    vd := kp_i*ed + xd - X_f*(1 + w/w_b)*iqm;
    vq := kp_i*eq + xq + X_f*(1 + w/w_b)*idm;
    vc_a := vd*ca - vq*sa;
    vc_b := vd*cb - vq*sb;
    vc_c := vd*cc - vq*sc;
    // SRF-PLL (forward Euler at Ts) with the synchronization methods' modifications
    (freeze_i, freeze_p, uq_ff) := Control.pllModes(sync_method, in_frt, ffc_active, a_est);
    uq_pll := uq - uq_ff;
    w := if freeze_p then x else kp*uq_pll + x;
    if not freeze_i then
      x := x + ki*Ts*uq_pll;
    end if;
    dlt := dlt + Ts*w;
    fpll := f_nom + w/(2*pi);
  end when;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 5e-6), __GridSync(maxStep = 5e-6));
end VSC;
