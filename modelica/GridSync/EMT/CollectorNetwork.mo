within GridSync.EMT;
model CollectorNetwork "Three-phase radial collector network: R-L branches and transformers, a shunt capacitance at every bus and converter terminal, trapezoidal rule solved by two sweeps over the tree"
  parameter Integer M = 1 "Number of buses (structural)";
  parameter Integer N = 1 "Number of converters (structural)";
  parameter Integer bus_parent[M] = fill(0, M) "Parent bus of bus m (0 = grid-connection point); parents numbered before their children (structural)" annotation(Evaluate = true);
  parameter Integer conv_bus[N] = fill(1, N) "Bus of converter k, 1..M (structural)" annotation(Evaluate = true);
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency";
  parameter Real Rb[M](each unit = "1") = fill(0.000941224, M) "Resistance of the branch from the parent of bus m to bus m (p.u.)";
  parameter Real Xb[M](each unit = "1") = fill(0.00269306, M) "Reactance at f_nom of the branch from the parent of bus m to bus m (p.u.)";
  parameter Real Rt[N](each unit = "1") = fill(0.002, N) "Resistance from the bus of converter k to its terminal (p.u.)";
  parameter Real Xt[N](each unit = "1") = fill(0.05, N) "Reactance at f_nom from the bus of converter k to its terminal (p.u.)";
  parameter Real Bb[M](each unit = "1", each min = 0) = fill(0.001, M) "Shunt susceptance at f_nom at bus m (p.u.; cable charging, > 0)";
  parameter Real Bt[N](each unit = "1", each min = 0) = fill(0.001, N) "Shunt susceptance at f_nom at the terminal of converter k (p.u., > 0)";
  parameter Real Rdb[M](each unit = "1", each min = 0) = fill(5.0, M) "Damping resistance in series with the shunt capacitance of bus m (p.u.; the losses that damp the network's natural frequencies, 0 = lossless)";
  parameter Real Rdt[N](each unit = "1", each min = 0) = fill(5.0, N) "Damping resistance in series with the shunt capacitance of terminal k (p.u.)";
  parameter Real h(unit = "s") = 5e-6 "Step of the trapezoidal rule";
  parameter Real ub_init_re[M](each unit = "1") = fill(1.0, M) "Initial voltage phasor of bus m, real part (p.u.)";
  parameter Real ub_init_im[M](each unit = "1") = fill(0.0, M) "Initial voltage phasor of bus m, imaginary part (p.u.)";
  parameter Real ib_init_re[M](each unit = "1") = fill(0.0, M) "Initial current phasor of the branch from bus m to its parent, real part (p.u.)";
  parameter Real ib_init_im[M](each unit = "1") = fill(0.0, M) "Initial current phasor of the branch from bus m to its parent, imaginary part (p.u.)";
  parameter Real u_init_re[N](each unit = "1") = fill(1.0, N) "Initial voltage phasor of terminal k, real part (p.u.)";
  parameter Real u_init_im[N](each unit = "1") = fill(0.0, N) "Initial voltage phasor of terminal k, imaginary part (p.u.)";
  parameter Real it_init_re[N](each unit = "1") = fill(0.0, N) "Initial current phasor from terminal k to its bus, real part (p.u.)";
  parameter Real it_init_im[N](each unit = "1") = fill(0.0, N) "Initial current phasor from terminal k to its bus, imaginary part (p.u.)";
  parameter Real u0_init_re(unit = "1") = 1.0 "Initial grid-connection-point voltage phasor, real part (p.u.; the start of the root branches' history)";
  parameter Real u0_init_im(unit = "1") = 0.0 "Initial grid-connection-point voltage phasor, imaginary part (p.u.)";
  input Real u0_a(start = 1) "Voltage at the grid-connection point, phase a (p.u.)";
  input Real u0_b(start = -0.5) "Voltage at the grid-connection point, phase b (p.u.)";
  input Real u0_c(start = -0.5) "Voltage at the grid-connection point, phase c (p.u.)";
  input Real i_a[N](each start = 0) "Current of converter k into its terminal, phase a (p.u.)";
  input Real i_b[N](each start = 0) "Current of converter k into its terminal, phase b (p.u.)";
  input Real i_c[N](each start = 0) "Current of converter k into its terminal, phase c (p.u.)";
  output Real u_a[N] "Terminal voltage of converter k, phase a (p.u.)";
  output Real u_b[N] "Terminal voltage of converter k, phase b (p.u.)";
  output Real u_c[N] "Terminal voltage of converter k, phase c (p.u.)";
  output Real i0_a "Total current from the network into the grid-connection point, phase a (p.u.)";
  output Real i0_b "Total current from the network into the grid-connection point, phase b (p.u.)";
  output Real i0_c "Total current from the network into the grid-connection point, phase c (p.u.)";
  output Real ub_a[M] "Voltage of bus m, phase a (p.u.)";
  output Real ub_b[M] "Voltage of bus m, phase b (p.u.)";
  output Real ub_c[M] "Voltage of bus m, phase c (p.u.)";
protected
  constant Real pi = 3.14159265358979323846;
  constant Real X_min(unit = "1") = 1e-6 "Smallest series reactance (a zero branch is a short inductor)";
  parameter Real w_b(unit = "rad/s") = 2*pi*f_nom "Base angular frequency";
  // companion conductances (trapezoidal rule, computed at each step from the parameters):
  // inductor i1 = g v1 + c i0 + g v0, capacitor i1 = gc (v1 - v0) - i0
  discrete Real gb[M];
  discrete Real cb[M];
  discrete Real gt[N];
  discrete Real ct[N];
  discrete Real gcb[M];
  discrete Real gct[N];
  discrete Real rcb[M] "History factor of the bus shunt branch";
  discrete Real rct[N] "History factor of the terminal shunt branch";
  discrete Real a "h/(2 L)";
  // state at the last step, phases stacked: [a 1..M, b 1..M, c 1..M] and [a 1..N, b, c]
  discrete Real vb[3*M] "Bus voltages";
  discrete Real ib[3*M] "Branch currents from bus m to its parent";
  discrete Real icb[3*M] "Bus shunt-branch currents";
  discrete Real vcb[3*M] "Bus capacitor voltages";
  discrete Real vt[3*N] "Terminal voltages";
  discrete Real it[3*N] "Transformer currents from terminal k to its bus";
  discrete Real ict[3*N] "Terminal shunt-branch currents";
  discrete Real vct[3*N] "Terminal capacitor voltages";
  discrete Real ip0[3*N] "Converter currents of the last step's inputs";
  discrete Real vp0[3] "Grid-connection-point voltage of the last step's inputs";
  discrete Real vp1[3] "Grid-connection-point voltage of the inputs of the step before";
  // work arrays of the sweeps
  discrete Real D[M] "Reduced diagonal of bus m (its subtree eliminated)";
  discrete Real S[M] "Reduced injection of bus m";
  discrete Real Jb[M] "History current of branch m";
  discrete Real Hb[M] "History current of the capacitor of bus m";
  discrete Real Jt[N] "History current of transformer k";
  discrete Real Ht[N] "History current of the capacitor of terminal k";
  discrete Real Jnk[N] "Converter current extrapolated to the middle of the step";
  discrete Real vpar "Parent voltage";
  discrete Real u0p "GCP voltage of the phase";
  discrete Real ip "Converter current of the phase";
  discrete Real vnew "New voltage";
initial equation
  for p in 0:2 loop
    for m in 1:M loop
      vb[p*M + m] = ub_init_re[m]*cos(w_b*time - p*2*pi/3) - ub_init_im[m]*sin(w_b*time - p*2*pi/3);
      ib[p*M + m] = ib_init_re[m]*cos(w_b*time - p*2*pi/3) - ib_init_im[m]*sin(w_b*time - p*2*pi/3);
      // steady state of the shunt branch: I = U j B/(1 + j B Rd)
      icb[p*M + m] = (Bb[m]*Bb[m]*Rdb[m]*ub_init_re[m] - Bb[m]*ub_init_im[m])/(1 + Bb[m]*Bb[m]*Rdb[m]*Rdb[m])*cos(w_b*time - p*2*pi/3) - (Bb[m]*Bb[m]*Rdb[m]*ub_init_im[m] + Bb[m]*ub_init_re[m])/(1 + Bb[m]*Bb[m]*Rdb[m]*Rdb[m])*sin(w_b*time - p*2*pi/3);
      vcb[p*M + m] = vb[p*M + m] - Rdb[m]*icb[p*M + m];
    end for;
    for k in 1:N loop
      vt[p*N + k] = u_init_re[k]*cos(w_b*time - p*2*pi/3) - u_init_im[k]*sin(w_b*time - p*2*pi/3);
      it[p*N + k] = it_init_re[k]*cos(w_b*time - p*2*pi/3) - it_init_im[k]*sin(w_b*time - p*2*pi/3);
      ict[p*N + k] = (Bt[k]*Bt[k]*Rdt[k]*u_init_re[k] - Bt[k]*u_init_im[k])/(1 + Bt[k]*Bt[k]*Rdt[k]*Rdt[k])*cos(w_b*time - p*2*pi/3) - (Bt[k]*Bt[k]*Rdt[k]*u_init_im[k] + Bt[k]*u_init_re[k])/(1 + Bt[k]*Bt[k]*Rdt[k]*Rdt[k])*sin(w_b*time - p*2*pi/3);
      vct[p*N + k] = vt[p*N + k] - Rdt[k]*ict[p*N + k];
      // the converter current one step before the start (transformer plus shunt branch), for
      // the first extrapolation
      ip0[p*N + k] = (it_init_re[k] + (Bt[k]*Bt[k]*Rdt[k]*u_init_re[k] - Bt[k]*u_init_im[k])/(1 + Bt[k]*Bt[k]*Rdt[k]*Rdt[k]))*cos(w_b*(time - h) - p*2*pi/3) - (it_init_im[k] + (Bt[k]*Bt[k]*Rdt[k]*u_init_im[k] + Bt[k]*u_init_re[k])/(1 + Bt[k]*Bt[k]*Rdt[k]*Rdt[k]))*sin(w_b*(time - h) - p*2*pi/3);
    end for;
    vp0[p + 1] = u0_init_re*cos(w_b*(time - h) - p*2*pi/3) - u0_init_im*sin(w_b*(time - h) - p*2*pi/3);
    vp1[p + 1] = u0_init_re*cos(w_b*(time - 2*h) - p*2*pi/3) - u0_init_im*sin(w_b*(time - 2*h) - p*2*pi/3);
  end for;
equation
  for m in 1:M loop
    assert(bus_parent[m] >= 0 and bus_parent[m] < m, "EMT.CollectorNetwork: every bus_parent[m] must satisfy 0 <= bus_parent[m] < m (0 = grid-connection point, parents numbered before their children)");
  end for;
  for k in 1:N loop
    assert(conv_bus[k] >= 1 and conv_bus[k] <= M, "EMT.CollectorNetwork: every conv_bus[k] must be a bus, 1 <= conv_bus[k] <= M");
  end for;
  assert(h > 0, "EMT.CollectorNetwork: the step h must be > 0");
  for k in 1:N loop
    u_a[k] = vt[k];
    u_b[k] = vt[N + k];
    u_c[k] = vt[2*N + k];
  end for;
  for m in 1:M loop
    ub_a[m] = vb[m];
    ub_b[m] = vb[M + m];
    ub_c[m] = vb[2*M + m];
  end for;
algorithm
  i0_a := 0;
  i0_b := 0;
  i0_c := 0;
  for m in 1:M loop
    if bus_parent[m] == 0 then
      i0_a := i0_a + ib[m];
      i0_b := i0_b + ib[M + m];
      i0_c := i0_c + ib[2*M + m];
    end if;
  end for;
algorithm
  when sample(0, h) then
    for m in 1:M loop
      a := h*w_b/(2*max(Xb[m], X_min));
      gb[m] := a/(1 + a*Rb[m]);
      cb[m] := (1 - a*Rb[m])/(1 + a*Rb[m]);
      // shunt branch: capacitor (companion 2 C/h) in series with the damping resistance
      gcb[m] := (2*Bb[m]/(w_b*h))/(1 + Rdb[m]*2*Bb[m]/(w_b*h));
      rcb[m] := 1/(1 + Rdb[m]*2*Bb[m]/(w_b*h));
    end for;
    for k in 1:N loop
      a := h*w_b/(2*max(Xt[k], X_min));
      gt[k] := a/(1 + a*Rt[k]);
      ct[k] := (1 - a*Rt[k])/(1 + a*Rt[k]);
      gct[k] := (2*Bt[k]/(w_b*h))/(1 + Rdt[k]*2*Bt[k]/(w_b*h));
      rct[k] := 1/(1 + Rdt[k]*2*Bt[k]/(w_b*h));
    end for;
    // The step (time - h, time] with the inputs held over it. Eliminating the tree from the
    // leaves up leaves every bus with a Norton equivalent (D, S) of its subtree; then the
    // voltages follow from the grid-connection point down: O(M + N), the same for the phases.
    for m in 1:M loop
      D[m] := gcb[m] + gb[m];
    end for;
    for k in 1:N loop
      D[conv_bus[k]] := D[conv_bus[k]] + gt[k]*gct[k]/(gt[k] + gct[k]);
    end for;
    for m in M:-1:1 loop
      if bus_parent[m] > 0 then
        D[bus_parent[m]] := D[bus_parent[m]] + gb[m]*(D[m] - gb[m])/D[m];
      end if;
    end for;
    for p in 0:2 loop
      // the inputs are the values at the start of the step, extrapolated linearly from the last
      // two: the GCP voltage to the middle of the step and held over it (second order in h, and
      // it damps the mode of the GCP capacitor with the root branches, see modelica/README.md)
      ip := if p == 0 then u0_a elseif p == 1 then u0_b else u0_c;
      u0p := 1.75*ip - vp0[p + 1] + 0.25*vp1[p + 1];
      vp1[p + 1] := vp0[p + 1];
      vp0[p + 1] := ip;
      for m in 1:M loop
        vpar := if bus_parent[m] == 0 then u0p else vb[p*M + bus_parent[m]];
        Jb[m] := cb[m]*ib[p*M + m] + gb[m]*(vb[p*M + m] - vpar);
        Hb[m] := gcb[m]*vcb[p*M + m] + rcb[m]*icb[p*M + m];
        S[m] := Hb[m] - Jb[m];
      end for;
      for k in 1:N loop
        Jt[k] := ct[k]*it[p*N + k] + gt[k]*(vt[p*N + k] - vb[p*M + conv_bus[k]]);
        Ht[k] := gct[k]*vct[p*N + k] + rct[k]*ict[p*N + k];
        // the converter current extrapolated to the end of the step
        ip := if p == 0 then i_a[k] elseif p == 1 then i_b[k] else i_c[k];
        Jnk[k] := 2*ip - ip0[p*N + k];
        ip0[p*N + k] := ip;
        S[conv_bus[k]] := S[conv_bus[k]] + Jt[k] + gt[k]*(Jnk[k] + Ht[k] - Jt[k])/(gt[k] + gct[k]);
      end for;
      for m in M:-1:1 loop
        if bus_parent[m] > 0 then
          S[bus_parent[m]] := S[bus_parent[m]] + Jb[m] + gb[m]*S[m]/D[m];
        end if;
      end for;
      // voltages from the grid-connection point down, then the element currents
      for m in 1:M loop
        vpar := if bus_parent[m] == 0 then u0p else vb[p*M + bus_parent[m]];
        vnew := (S[m] + gb[m]*vpar)/D[m];
        ib[p*M + m] := gb[m]*(vnew - vpar) + Jb[m];
        icb[p*M + m] := gcb[m]*vnew - Hb[m];
        vcb[p*M + m] := vnew - Rdb[m]*icb[p*M + m];
        vb[p*M + m] := vnew;
      end for;
      for k in 1:N loop
        vnew := (Jnk[k] + Ht[k] - Jt[k] + gt[k]*vb[p*M + conv_bus[k]])/(gct[k] + gt[k]);
        it[p*N + k] := gt[k]*(vnew - vb[p*M + conv_bus[k]]) + Jt[k];
        ict[p*N + k] := gct[k]*vnew - Ht[k];
        vct[p*N + k] := vnew - Rdt[k]*ict[p*N + k];
        vt[p*N + k] := vnew;
      end for;
    end for;
  end when;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 5e-6), __GridSync(maxStep = 5e-6));
end CollectorNetwork;
