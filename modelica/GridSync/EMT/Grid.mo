within GridSync.EMT;
model Grid "Three-phase Thevenin source behind R + (L || (R_p + C_p)) with a shunt capacitance at the grid-connection point and a scheduled balanced or asymmetrical fault whose poles open at current zero (trapezoidal rule)"
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency";
  parameter Real U_pre(unit = "1") = 1.0 "Magnitude of E before and after the fault (p.u.)";
  parameter Real R(unit = "1") = 0.1 "Resistance of the source impedance (p.u.)";
  parameter Real X(unit = "1") = 0.3 "Reactance of the source impedance at f_nom (p.u.)";
  parameter Real t_fault(unit = "s") = 0.2 "Fault inception time (the fault's poles close, or the balanced dip starts, at the first sample at or after it)";
  parameter Real t_clear(unit = "s") = 0.7 "Fault clearance time: a balanced dip ends at the first sample at or after it; a pole of an asymmetrical fault opens at the first sample after the first zero of its current later than t_clear (times within 1 ns taken as equal)";
  parameter Integer fault_type(min = 0, max = 3) = 0 "0 abc: balanced dip of E to U_fault with phase_jump; 1 ag, 2 bc, 3 bcg: fault at the grid-connection point through R_fault, E stays at U_pre";
  parameter Real U_fault(unit = "1") = 0.05 "fault_type 0: residual magnitude of E during the fault (p.u.)";
  parameter Real phase_jump(unit = "rad") = 0.0 "fault_type 0: jump of the angle of E at inception, undone at clearance";
  parameter Boolean Z_change = false "fault_type 0: the source impedance is R_fault + j X_fault during the fault";
  parameter Real R_fault(unit = "1") = 0.1 "fault_type 1-3: fault resistance at the grid-connection point (per phase to ground, or between b and c); fault_type 0 with Z_change: source resistance during the fault (p.u.)";
  parameter Real X_fault(unit = "1") = 0.3 "fault_type 0 with Z_change: source reactance during the fault (p.u.)";
  parameter Real df(unit = "Hz") = 0.0 "Constant frequency offset of E from f_nom";
  parameter Real B_gcp(unit = "1", min = 0) = 0.001 "Shunt susceptance at the grid-connection point at f_nom (p.u., > 0)";
  parameter Real R_p(unit = "1") = 30 "Damping resistance across the source inductance, in series with the damping capacitor (p.u.; damps the resonance of the source inductance with B_gcp)";
  parameter Real X_p(unit = "1", min = 0) = 300 "Reactance at f_nom of the damping capacitor in series with R_p (p.u.; blocks the damper at f_nom: it adds X^2 R_p/(R_p^2 + X_p^2) of resistance there; 0: no capacitor, R_p directly across the inductance)";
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
  parameter Real kden = R_p*R_p + (X - X_p)*(X - X_p) "|R_p + j (X - X_p)|^2";
  parameter Real kr = (R_p*R_p - X_p*(X - X_p))/kden "Re of (R_p - j X_p)/(R_p + j (X - X_p)): the share of the source current in its inductance at f_nom";
  parameter Real ki = -R_p*X/kden "Im of that share";
  // state at t_last (right after it: the switching there applied), phases a, b, c
  discrete Real us[3] "GCP voltage";
  discrete Real igs[3] "Source-branch current (from the GCP into the source)";
  discrete Real ils[3] "Current of the source inductance";
  discrete Real vcs[3] "Voltage of the damping capacitor";
  discrete Real ids[3] "Current of the damping branch";
  discrete Real vxs[3] "Voltage across the source inductance";
  discrete Real iFs[3] "Source-branch plus fault current";
  discrete Real es[3] "Source voltage";
  discrete Real ins[3] "Current into the grid at t_last (the input held over the step that ended there)";
  discrete Real ins2[3] "Current into the grid one step before t_last";
  discrete Boolean fcs[3](each start = false, each fixed = true) "Fault pole k closed after t_last: 1 phase a to ground (ag), 2 phase b to ground (bcg) or b to c (bc), 3 phase c to ground (bcg)";
  discrete Real ips[3](each start = 0, each fixed = true) "Current of fault pole k at t_last, before the switching there";
  discrete Real t_last(unit = "s", start = 0) "Last finalized instant of the trapezoidal rule";
  Real o_dt;
  Real o_dip;
  Real o_E;
  Real o_c;
  Real o_s;
  Real o_Rg;
  Real o_a;
  Real o_kp;
  Real o_gd;
  Real o_gs;
  Real o_gc;
  Real o_g1;
  Real o_g2;
  Real o_g3;
  Real o_gbc;
  Real o_det;
  Real o_e[3];
  Real o_Jd[3];
  Real o_j[3];
  Real o_r[3];
  Real o_gcx[3];
  Real o_d[3];
  Real o_v[3];
  discrete Real s_dt;
  discrete Real s_dip;
  discrete Real s_E;
  discrete Real s_c;
  discrete Real s_s;
  discrete Real s_Rg;
  discrete Real s_a;
  discrete Real s_kp;
  discrete Real s_gd;
  discrete Real s_gs;
  discrete Real s_gc;
  discrete Real s_g1;
  discrete Real s_g2;
  discrete Real s_g3;
  discrete Real s_gbc;
  discrete Real s_det;
  discrete Real s_e[3];
  discrete Real s_Jd[3];
  discrete Real s_j[3];
  discrete Real s_r[3];
  discrete Real s_gcx[3];
  discrete Real s_d[3];
  discrete Real s_v[3];
  discrete Real tt(unit = "s");
  discrete Real sEp;
  discrete Real sep[3];
  discrete Real sRp;
  discrete Real s_il[3];
  discrete Real s_ip[3];
  discrete Boolean s_fc[3];
  discrete Boolean sdipp;
  discrete Real s_id[3];
initial equation
  t_last = time;
  for p in 1:3 loop
    us[p] = (u_init_re)*cos(w_b*time - (p - 1)*2*pi/3) - (u_init_im)*sin(w_b*time - (p - 1)*2*pi/3);
    igs[p] = (ig_init_re)*cos(w_b*time - (p - 1)*2*pi/3) - (ig_init_im)*sin(w_b*time - (p - 1)*2*pi/3);
    // the steady state at f_nom: the source current splits between the inductance and the damping branch
    ils[p] = (ig_init_re*kr - ig_init_im*ki)*cos(w_b*time - (p - 1)*2*pi/3) - (ig_init_re*ki + ig_init_im*kr)*sin(w_b*time - (p - 1)*2*pi/3);
    ids[p] = igs[p] - ils[p];
    vcs[p] = (X_p*(ig_init_im - (ig_init_re*ki + ig_init_im*kr)))*cos(w_b*time - (p - 1)*2*pi/3) - (-X_p*(ig_init_re - (ig_init_re*kr - ig_init_im*ki)))*sin(w_b*time - (p - 1)*2*pi/3);
    vxs[p] = (-X*(ig_init_re*ki + ig_init_im*kr))*cos(w_b*time - (p - 1)*2*pi/3) - (X*(ig_init_re*kr - ig_init_im*ki))*sin(w_b*time - (p - 1)*2*pi/3);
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
  assert(X_p >= 0, "EMT.Grid: X_p must be >= 0 (0: no damping capacitor)");
  // the source monitors at the instant of the outputs (the communication point)
  e_a = if time > t_last + 0.5*h then o_e[1] else es[1];
  e_b = if time > t_last + 0.5*h then o_e[2] else es[2];
  e_c = if time > t_last + 0.5*h then o_e[3] else es[3];
  u_a = if time > t_last + 0.5*h then o_v[1] else us[1];
  u_b = if time > t_last + 0.5*h then o_v[2] else us[2];
  u_c = if time > t_last + 0.5*h then o_v[3] else us[3];
algorithm
  // the voltage at t_last + h (the communication point): one step from t_last with the network
  // current of that instant (direct feedthrough: the capacitor node is solved with it). It reads
  // time only through t_last, so its time derivative is that of the current (0 from the discrete
  // network outputs): a master's input extrapolation leaves the network's inputs held.
  o_dt := (t_last + h) - t_last;
  // the source at the end of the step, before a switching there (the dip is on in (t_fault, t_clear])
  o_dip := if fault_type == 0 and (t_last + h) > t_fault + t_eps and (t_last + h) <= t_clear + t_eps then 1.0 else 0.0;
  o_E := if o_dip > 0.5 then U_fault else U_pre;
  o_c := cos(2*pi*(f_nom + df)*(t_last + h) + (if o_dip > 0.5 then phase_jump else 0.0));
  o_s := sin(2*pi*(f_nom + df)*(t_last + h) + (if o_dip > 0.5 then phase_jump else 0.0));
  o_e[1] := o_E*o_c;
  o_e[2] := o_E*(-0.5*o_c + c3*o_s);
  o_e[3] := o_E*(-0.5*o_c - c3*o_s);
  // the source impedance of the step: the one in force after t_last
  o_Rg := if Z_change and fault_type == 0 and t_last >= t_fault - t_eps and t_last < t_clear - t_eps then R_fault else R;
  o_a := o_dt*w_b/(2*max(if Z_change and fault_type == 0 and t_last >= t_fault - t_eps and t_last < t_clear - t_eps then X_fault else X, X_min));
  // damping branch R_p + C_p (trapezoidal): id1 = gd vx1 + Jd, Jd = -gd (vC0 + kp id0), kp = dt/(2 C_p)
  o_kp := o_dt*w_b*X_p/2;
  o_gd := 1/(R_p + o_kp);
  o_gs := (o_a + o_gd)/(1 + o_Rg*(o_a + o_gd));
  o_gc := 2*B_gcp/(w_b*o_dt);
  // the fault poles of the step
  o_g1 := if fault_type == 1 and fcs[1] then gf else 0.0;
  o_g2 := if fault_type == 3 and fcs[2] then gf else 0.0;
  o_g3 := if fault_type == 3 and fcs[3] then gf else 0.0;
  o_gbc := if fault_type == 2 and fcs[2] then gf else 0.0;
  for p in 1:3 loop
    // source branch: ig1 = gs (u1 - e1) + j, j = (iL0 + a vx0 + Jd)/(1 + Rg (a + gd)); GCP capacitor by the
    // trapezoidal rule, gc (u1 - u0) = 2 i - iF1 - iF0, i the step's mean network current, or by backward
    // Euler while a fault pole at the phase is closed (gc/2 (u1 - u0) = i1 - iF1: the pole's R C is far
    // shorter than the step, where the trapezoidal rule alternates)
    o_Jd[p] := -o_gd*(vcs[p] + o_kp*ids[p]);
    o_j[p] := (ils[p] + o_a*vxs[p] + o_Jd[p])/(1 + o_Rg*(o_a + o_gd));
    if (p == 1 and o_g1 > 0) or (p == 2 and (o_g2 > 0 or o_gbc > 0)) or (p == 3 and (o_g3 > 0 or o_gbc > 0)) then
      o_gcx[p] := 0.5*o_gc;
      o_r[p] := (if p == 1 then i_a elseif p == 2 then i_b else i_c) + o_gcx[p]*us[p] - o_j[p] + o_gs*o_e[p];
    else
      o_gcx[p] := o_gc;
      o_r[p] := 2*(w1*(if p == 1 then i_a elseif p == 2 then i_b else i_c) + w0*ins[p] + wm*ins2[p]) + o_gcx[p]*us[p] - iFs[p] - o_j[p] + o_gs*o_e[p];
    end if;
    o_d[p] := o_gcx[p] + o_gs;
  end for;
  o_det := (o_d[2] + o_g2 + o_gbc)*(o_d[3] + o_g3 + o_gbc) - o_gbc*o_gbc;
  o_v[1] := o_r[1]/(o_d[1] + o_g1);
  o_v[2] := ((o_d[3] + o_g3 + o_gbc)*o_r[2] + o_gbc*o_r[3])/o_det;
  o_v[3] := (o_gbc*o_r[2] + (o_d[2] + o_g2 + o_gbc)*o_r[3])/o_det;
algorithm
  // The sample at the end of the step (tt, tt + h] finalizes tt: the input held over that step
  // is the network's current at tt, the one the outputs at tt were computed with
  // (modelica/README.md, EMT integration).
  when sample(0, h) then
    tt := time - h;
    if tt > t_last + 0.5*h then
      s_dt := tt - t_last;
      // the source at the end of the step, before a switching there (the dip is on in (t_fault, t_clear])
      s_dip := if fault_type == 0 and tt > t_fault + t_eps and tt <= t_clear + t_eps then 1.0 else 0.0;
      s_E := if s_dip > 0.5 then U_fault else U_pre;
      s_c := cos(2*pi*(f_nom + df)*tt + (if s_dip > 0.5 then phase_jump else 0.0));
      s_s := sin(2*pi*(f_nom + df)*tt + (if s_dip > 0.5 then phase_jump else 0.0));
      s_e[1] := s_E*s_c;
      s_e[2] := s_E*(-0.5*s_c + c3*s_s);
      s_e[3] := s_E*(-0.5*s_c - c3*s_s);
      // the source impedance of the step: the one in force after t_last
      s_Rg := if Z_change and fault_type == 0 and t_last >= t_fault - t_eps and t_last < t_clear - t_eps then R_fault else R;
      s_a := s_dt*w_b/(2*max(if Z_change and fault_type == 0 and t_last >= t_fault - t_eps and t_last < t_clear - t_eps then X_fault else X, X_min));
      // damping branch R_p + C_p (trapezoidal): id1 = gd vx1 + Jd, Jd = -gd (vC0 + kp id0), kp = dt/(2 C_p)
      s_kp := s_dt*w_b*X_p/2;
      s_gd := 1/(R_p + s_kp);
      s_gs := (s_a + s_gd)/(1 + s_Rg*(s_a + s_gd));
      s_gc := 2*B_gcp/(w_b*s_dt);
      // the fault poles of the step
      s_g1 := if fault_type == 1 and fcs[1] then gf else 0.0;
      s_g2 := if fault_type == 3 and fcs[2] then gf else 0.0;
      s_g3 := if fault_type == 3 and fcs[3] then gf else 0.0;
      s_gbc := if fault_type == 2 and fcs[2] then gf else 0.0;
      for p in 1:3 loop
        // source branch: ig1 = gs (u1 - e1) + j, j = (iL0 + a vx0 + Jd)/(1 + Rg (a + gd)); GCP capacitor by the
        // trapezoidal rule, gc (u1 - u0) = 2 i - iF1 - iF0, i the step's mean network current, or by backward
        // Euler while a fault pole at the phase is closed (gc/2 (u1 - u0) = i1 - iF1: the pole's R C is far
        // shorter than the step, where the trapezoidal rule alternates)
        s_Jd[p] := -s_gd*(vcs[p] + s_kp*ids[p]);
        s_j[p] := (ils[p] + s_a*vxs[p] + s_Jd[p])/(1 + s_Rg*(s_a + s_gd));
        if (p == 1 and s_g1 > 0) or (p == 2 and (s_g2 > 0 or s_gbc > 0)) or (p == 3 and (s_g3 > 0 or s_gbc > 0)) then
          s_gcx[p] := 0.5*s_gc;
          s_r[p] := (if p == 1 then i_a elseif p == 2 then i_b else i_c) + s_gcx[p]*us[p] - s_j[p] + s_gs*s_e[p];
        else
          s_gcx[p] := s_gc;
          s_r[p] := 2*(w1*(if p == 1 then i_a elseif p == 2 then i_b else i_c) + w0*ins[p] + wm*ins2[p]) + s_gcx[p]*us[p] - iFs[p] - s_j[p] + s_gs*s_e[p];
        end if;
        s_d[p] := s_gcx[p] + s_gs;
      end for;
      s_det := (s_d[2] + s_g2 + s_gbc)*(s_d[3] + s_g3 + s_gbc) - s_gbc*s_gbc;
      s_v[1] := s_r[1]/(s_d[1] + s_g1);
      s_v[2] := ((s_d[3] + s_g3 + s_gbc)*s_r[2] + s_gbc*s_r[3])/s_det;
      s_v[3] := (s_gbc*s_r[2] + (s_d[2] + s_g2 + s_gbc)*s_r[3])/s_det;
      // the state at tt: the continuous one (inductor current, capacitor voltages) and the fault poles' currents
      for p in 1:3 loop
        s_il[p] := s_gs*(s_v[p] - s_e[p]) + s_j[p];
        vxs[p] := s_v[p] - s_e[p] - s_Rg*s_il[p];
        s_id[p] := s_gd*vxs[p] + s_Jd[p];
        ils[p] := s_il[p] - s_id[p];
        vcs[p] := vcs[p] + s_kp*(ids[p] + s_id[p]);
      end for;
      s_ip[1] := s_g1*s_v[1];
      s_ip[2] := s_g2*s_v[2] + s_gbc*(s_v[2] - s_v[3]);
      s_ip[3] := s_g3*s_v[3];
      // the switching at tt: a pole closes at inception; a closed pole opens once its current has passed
      // zero in a step that starts at or after t_clear (a breaker interrupts at current zero)
      for k in 1:3 loop
        s_fc[k] := if fcs[k] then not (t_last >= t_clear - t_eps and s_ip[k]*ips[k] <= 0) else tt >= t_fault - t_eps and tt < t_clear - t_eps;
      end for;
      sdipp := fault_type == 0 and tt >= t_fault - t_eps and tt < t_clear - t_eps;
      sEp := if sdipp then U_fault else U_pre;
      sRp := if Z_change and sdipp then R_fault else R;
      for p in 1:3 loop
        sep[p] := sEp*cos(2*pi*(f_nom + df)*tt + (if sdipp then phase_jump else 0.0) - (p - 1)*2*pi/3);
        // the branch currents after the switching, from the continuous state: ig = iL + (u - e - R ig - vC)/R_p
        igs[p] := (ils[p] + (s_v[p] - sep[p] - vcs[p])/R_p)/(1 + sRp/R_p);
        vxs[p] := s_v[p] - sep[p] - sRp*igs[p];
        ids[p] := igs[p] - ils[p];
        us[p] := s_v[p];
        es[p] := sep[p];
      end for;
      iFs[1] := igs[1] + (if fault_type == 1 and s_fc[1] then gf*s_v[1] else 0.0);
      iFs[2] := igs[2] + (if fault_type == 3 and s_fc[2] then gf*s_v[2] else 0.0) + (if fault_type == 2 and s_fc[2] then gf*(s_v[2] - s_v[3]) else 0.0);
      iFs[3] := igs[3] + (if fault_type == 3 and s_fc[3] then gf*s_v[3] else 0.0) + (if fault_type == 2 and s_fc[2] then gf*(s_v[3] - s_v[2]) else 0.0);
      ips := s_ip;
      fcs := s_fc;
      ins2 := ins;
      t_last := tt;
    end if;
    ins[1] := i_a;
    ins[2] := i_b;
    ins[3] := i_c;
  end when;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 5e-6), __GridSync(maxStep = 5e-6));
end Grid;
