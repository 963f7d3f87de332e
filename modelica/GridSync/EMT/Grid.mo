within GridSync.EMT;
model Grid "Three-phase Thevenin source behind R + (L || R_p) with a shunt capacitance at the grid-connection point and a scheduled balanced or asymmetrical fault (trapezoidal rule)"
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency";
  parameter Real U_pre(unit = "1") = 1.0 "Magnitude of E before and after the fault (p.u.)";
  parameter Real R(unit = "1") = 0.1 "Resistance of the source impedance (p.u.)";
  parameter Real X(unit = "1") = 0.3 "Reactance of the source impedance at f_nom (p.u.)";
  parameter Real t_fault(unit = "s") = 0.2 "Fault inception time";
  parameter Real t_clear(unit = "s") = 0.7 "Fault clearance time (the fault is active for t_fault <= time < t_clear, times within 1 ns taken as equal)";
  parameter Integer fault_type(min = 0, max = 3) = 0 "0 abc: balanced dip of E to U_fault with phase_jump; 1 ag, 2 bc, 3 bcg: fault at the grid-connection point through R_fault, E stays at U_pre";
  parameter Real U_fault(unit = "1") = 0.05 "fault_type 0: residual magnitude of E during the fault (p.u.)";
  parameter Real phase_jump(unit = "rad") = 0.0 "fault_type 0: jump of the angle of E at inception, undone at clearance";
  parameter Boolean Z_change = false "fault_type 0: the source impedance is R_fault + j X_fault during the fault";
  parameter Real R_fault(unit = "1") = 0.1 "fault_type 1-3: fault resistance at the grid-connection point (per phase to ground, or between b and c); fault_type 0 with Z_change: source resistance during the fault (p.u.)";
  parameter Real X_fault(unit = "1") = 0.3 "fault_type 0 with Z_change: source reactance during the fault (p.u.)";
  parameter Real df(unit = "Hz") = 0.0 "Constant frequency offset of E from f_nom";
  parameter Real B_gcp(unit = "1", min = 0) = 0.001 "Shunt susceptance at the grid-connection point at f_nom (p.u., > 0)";
  parameter Real R_p(unit = "1") = 30 "Damping resistance in parallel with the source inductance (p.u.; damps the resonance of the source inductance with B_gcp, adds X^2/R_p of resistance at f_nom)";
  parameter Real h(unit = "s") = 5e-6 "Step of the trapezoidal rule (the communication step must be a multiple of it)";
  parameter Real u_init_re(unit = "1") = 1.0 "Initial grid-connection-point voltage phasor, real part (p.u.)";
  parameter Real u_init_im(unit = "1") = 0.0 "Initial grid-connection-point voltage phasor, imaginary part (p.u.)";
  parameter Real ig_init_re(unit = "1") = 0.0 "Initial source-branch current phasor (from the grid-connection point into the source), real part (p.u.)";
  parameter Real ig_init_im(unit = "1") = 0.0 "Initial source-branch current phasor, imaginary part (p.u.)";
  input Real i_a(start = 0) "Current into the grid at the grid-connection point, phase a (p.u.)";
  input Real i_b(start = 0) "Current into the grid at the grid-connection point, phase b (p.u.)";
  input Real i_c(start = 0) "Current into the grid at the grid-connection point, phase c (p.u.)";
  output Real u_a "Voltage at the grid-connection point, phase a (p.u.)";
  output Real u_b "Voltage at the grid-connection point, phase b (p.u.)";
  output Real u_c "Voltage at the grid-connection point, phase c (p.u.)";
  output Real e_a "Source voltage, phase a (p.u.)";
  output Real e_b "Source voltage, phase b (p.u.)";
  output Real e_c "Source voltage, phase c (p.u.)";
protected
  constant Real pi = 3.14159265358979323846;
  constant Real t_eps(unit = "s") = 1e-9 "Times this close to t_fault or t_clear count as at them";
  constant Real R_min(unit = "1") = 1e-6 "Smallest fault resistance (a bolted fault)";
  constant Real X_min(unit = "1") = 1e-6 "Smallest source reactance";
  constant Real c3 = 0.86602540378443864676 "sin(2 pi/3)";
  constant Real w1 = 0.6 "Weight of the network current at the end of the step in the step's mean current";
  constant Real w0 = 0.3 "Weight of the current at the start of the step";
  constant Real wm = 0.1 "Weight of the current one step before the start";
  parameter Real w_b(unit = "rad/s") = 2*pi*f_nom "Base angular frequency";
  parameter Real gf(unit = "1") = 1/max(R_fault, R_min) "Fault conductance";
  parameter Real kr = R_p*R_p/(R_p*R_p + X*X) "Re of R_p/(R_p + j X): the share of the source current in its inductance";
  parameter Real ki = -R_p*X/(R_p*R_p + X*X) "Im of R_p/(R_p + j X)";
  // state at t_last, phases a, b, c
  discrete Real us[3] "GCP voltage";
  discrete Real igs[3] "Source-branch current (from the GCP into the source)";
  discrete Real ils[3] "Current of the source inductance";
  discrete Real iFs[3] "Source-branch plus fault current";
  discrete Real es[3] "Source voltage";
  discrete Real ins[3] "Current into the grid at t_last (the input held over the step that ended there)";
  discrete Real ins2[3] "Current into the grid one step before t_last";
  discrete Real t_last(unit = "s", start = 0) "Last finalized instant of the trapezoidal rule";
  // work variables: the step to time (outputs) and the step finalized at a sample (to tt)
  Real o_dt;
  Real o_dip "1 during a balanced dip at t_last + h";
  Real o_E;
  Real o_c;
  Real o_s;
  Real o_e[3];
  Real o_f "1 during the fault at t_last + h";
  Real o_Rg;
  Real o_a;
  Real o_gs;
  Real o_gc;
  Real o_j[3];
  Real o_r[3];
  Real o_ga;
  Real o_gg;
  Real o_gbc;
  Real o_d;
  Real o_det;
  Real o_v[3];
  discrete Real tt(unit = "s");
  discrete Real se[3];
  discrete Real sE;
  discrete Boolean sdip;
  discrete Real s_dt;
  discrete Boolean s_f;
  discrete Real s_Rg;
  discrete Real s_a;
  discrete Real s_gs;
  discrete Real s_gc;
  discrete Real s_j[3];
  discrete Real s_r[3];
  discrete Real s_ga;
  discrete Real s_gg;
  discrete Real s_gbc;
  discrete Real s_d;
  discrete Real s_det;
  discrete Real s_v[3];
initial equation
  t_last = time;
  for p in 1:3 loop
    us[p] = u_init_re*cos(w_b*time - (p - 1)*2*pi/3) - u_init_im*sin(w_b*time - (p - 1)*2*pi/3);
    igs[p] = ig_init_re*cos(w_b*time - (p - 1)*2*pi/3) - ig_init_im*sin(w_b*time - (p - 1)*2*pi/3);
    // in the steady state the source inductance carries ig R_p/(R_p + j X)
    ils[p] = (ig_init_re*kr - ig_init_im*ki)*cos(w_b*time - (p - 1)*2*pi/3) - (ig_init_re*ki + ig_init_im*kr)*sin(w_b*time - (p - 1)*2*pi/3);
    iFs[p] = igs[p];
    // the network current in the steady state: the source branch plus the capacitor's j B u
    ins[p] = (ig_init_re - B_gcp*u_init_im)*cos(w_b*time - (p - 1)*2*pi/3) - (ig_init_im + B_gcp*u_init_re)*sin(w_b*time - (p - 1)*2*pi/3);
    ins2[p] = (ig_init_re - B_gcp*u_init_im)*cos(w_b*(time - h) - (p - 1)*2*pi/3) - (ig_init_im + B_gcp*u_init_re)*sin(w_b*(time - h) - (p - 1)*2*pi/3);
    es[p] = (if fault_type == 0 and time >= t_fault - t_eps and time < t_clear - t_eps then U_fault else U_pre)*cos(2*pi*(f_nom + df)*time + (if fault_type == 0 and time >= t_fault - t_eps and time < t_clear - t_eps then phase_jump else 0.0) - (p - 1)*2*pi/3);
  end for;
equation
  assert(h > 0, "EMT.Grid: the step h must be > 0");
  assert(R_fault >= 0, "EMT.Grid: R_fault must be >= 0");
  assert(B_gcp > 0, "EMT.Grid: B_gcp must be > 0 (the grid-connection point is a capacitor node)");
  assert(R_p > 0, "EMT.Grid: R_p must be > 0 (a large value: no damping)");
  // the source monitors at the instant of the outputs (the communication point)
  e_a = if time > t_last + 0.5*h then o_e[1] else es[1];
  e_b = if time > t_last + 0.5*h then o_e[2] else es[2];
  e_c = if time > t_last + 0.5*h then o_e[3] else es[3];
  u_a = if time > t_last + 0.5*h then o_v[1] else us[1];
  u_b = if time > t_last + 0.5*h then o_v[2] else us[2];
  u_c = if time > t_last + 0.5*h then o_v[3] else us[3];
algorithm
  // the voltage at t_last + h (the communication point): one trapezoidal step from t_last with
  // the present current (direct feedthrough: the capacitor node is solved with the network
  // current of the same instant). It reads time only through t_last, so its time derivative is
  // that of the current (0 from the discrete network outputs): a master's input extrapolation
  // leaves the network's inputs held.
  o_dt := h;
  o_f := if t_last + h >= t_fault - t_eps and t_last + h < t_clear - t_eps then 1.0 else 0.0;
  o_dip := if fault_type == 0 then o_f else 0.0;
  o_E := if o_dip > 0.5 then U_fault else U_pre;
  o_c := cos(2*pi*(f_nom + df)*(t_last + h) + (if o_dip > 0.5 then phase_jump else 0.0));
  o_s := sin(2*pi*(f_nom + df)*(t_last + h) + (if o_dip > 0.5 then phase_jump else 0.0));
  o_e[1] := o_E*o_c;
  o_e[2] := o_E*(-0.5*o_c + c3*o_s);
  o_e[3] := o_E*(-0.5*o_c - c3*o_s);
  o_Rg := if o_f > 0.5 and fault_type == 0 and Z_change then R_fault else R;
  o_a := o_dt*w_b/(2*max(if o_f > 0.5 and fault_type == 0 and Z_change then X_fault else X, X_min));
  o_gs := (o_a + 1/R_p)/(1 + o_Rg*(o_a + 1/R_p));
  o_gc := 2*B_gcp/(w_b*o_dt);
  for p in 1:3 loop
    // source branch R + (L || R_p): ig1 = gs (u1 - e1) + j, j = (iL0 + a vx0)/(1 + Rg (a + 1/R_p)),
    // vx0 = u0 - e0 - Rg ig0; capacitor with the current into the grid constant over the step:
    // gc (u1 - u0) = 2 i - iF1 - iF0, iF = source-branch current + fault current
    o_j[p] := (ils[p] + o_a*(us[p] - es[p] - o_Rg*igs[p]))/(1 + o_Rg*(o_a + 1/R_p));
    o_r[p] := 2*(w1*(if p == 1 then i_a elseif p == 2 then i_b else i_c) + w0*ins[p] + wm*ins2[p]) + o_gc*us[p] - iFs[p] - o_j[p] + o_gs*o_e[p];
  end for;
  o_ga := if o_f > 0.5 and fault_type == 1 then gf else 0.0;
  o_gg := if o_f > 0.5 and fault_type == 3 then gf else 0.0;
  o_gbc := if o_f > 0.5 and fault_type == 2 then gf else 0.0;
  o_d := o_gc + o_gs;
  o_det := (o_d + o_gg + o_gbc)*(o_d + o_gg + o_gbc) - o_gbc*o_gbc;
  o_v[1] := o_r[1]/(o_d + o_ga);
  o_v[2] := ((o_d + o_gg + o_gbc)*o_r[2] + o_gbc*o_r[3])/o_det;
  o_v[3] := (o_gbc*o_r[2] + (o_d + o_gg + o_gbc)*o_r[3])/o_det;
algorithm
  // The sample at the end of the step (tt, tt + h] finalizes tt: the input held over that step
  // is the network's current at tt, the one the outputs at tt were computed with (that current
  // stands for the step (t_last, tt], see modelica/README.md, EMT integration).
  when sample(0, h) then
    tt := time - h;
    if tt > t_last + 0.5*h then
      sdip := fault_type == 0 and tt >= t_fault - t_eps and tt < t_clear - t_eps;
      sE := if sdip then U_fault else U_pre;
      se[1] := sE*cos(2*pi*(f_nom + df)*tt + (if sdip then phase_jump else 0.0));
      se[2] := sE*cos(2*pi*(f_nom + df)*tt + (if sdip then phase_jump else 0.0) - 2*pi/3);
      se[3] := sE*cos(2*pi*(f_nom + df)*tt + (if sdip then phase_jump else 0.0) + 2*pi/3);
    s_dt := tt - t_last;
      s_f := tt >= t_fault - t_eps and tt < t_clear - t_eps;
      s_Rg := if s_f and fault_type == 0 and Z_change then R_fault else R;
      s_a := s_dt*w_b/(2*max(if s_f and fault_type == 0 and Z_change then X_fault else X, X_min));
      s_gs := (s_a + 1/R_p)/(1 + s_Rg*(s_a + 1/R_p));
      s_gc := 2*B_gcp/(w_b*s_dt);
      for p in 1:3 loop
        // source branch R + (L || R_p): ig1 = gs (u1 - e1) + j, j = (iL0 + a vx0)/(1 + Rg (a + 1/R_p)),
        // vx0 = u0 - e0 - Rg ig0; capacitor with the current into the grid constant over the step:
        // gc (u1 - u0) = 2 i - iF1 - iF0, iF = source-branch current + fault current
        s_j[p] := (ils[p] + s_a*(us[p] - es[p] - s_Rg*igs[p]))/(1 + s_Rg*(s_a + 1/R_p));
        s_r[p] := 2*(w1*(if p == 1 then i_a elseif p == 2 then i_b else i_c) + w0*ins[p] + wm*ins2[p]) + s_gc*us[p] - iFs[p] - s_j[p] + s_gs*se[p];
      end for;
      s_ga := if s_f and fault_type == 1 then gf else 0.0;
      s_gg := if s_f and fault_type == 3 then gf else 0.0;
      s_gbc := if s_f and fault_type == 2 then gf else 0.0;
      s_d := s_gc + s_gs;
      s_det := (s_d + s_gg + s_gbc)*(s_d + s_gg + s_gbc) - s_gbc*s_gbc;
      s_v[1] := s_r[1]/(s_d + s_ga);
      s_v[2] := ((s_d + s_gg + s_gbc)*s_r[2] + s_gbc*s_r[3])/s_det;
      s_v[3] := (s_gbc*s_r[2] + (s_d + s_gg + s_gbc)*s_r[3])/s_det;
      for p in 1:3 loop
        igs[p] := s_gs*(s_v[p] - se[p]) + s_j[p];
        ils[p] := igs[p] - (s_v[p] - se[p] - s_Rg*igs[p])/R_p;
        us[p] := s_v[p];
        es[p] := se[p];
      end for;
      iFs[1] := igs[1] + s_ga*s_v[1];
      iFs[2] := igs[2] + s_gg*s_v[2] + s_gbc*(s_v[2] - s_v[3]);
      iFs[3] := igs[3] + s_gg*s_v[3] + s_gbc*(s_v[3] - s_v[2]);
      t_last := tt;
      ins2 := ins;
    end if;
    ins[1] := i_a;
    ins[2] := i_b;
    ins[3] := i_c;
  end when;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 5e-6), __GridSync(maxStep = 5e-6));
end Grid;
