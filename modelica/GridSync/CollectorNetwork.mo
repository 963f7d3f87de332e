within GridSync;
model CollectorNetwork "Radial collector network: M buses on a tree hanging from the grid-connection point, N converters on the buses"
  parameter Integer M = 1 "Number of buses (structural)";
  parameter Integer N = 1 "Number of converters (structural)";
  parameter Integer bus_parent[M] = fill(0, M) "Parent bus of bus m (0 = grid-connection point); parents numbered before their children (structural)" annotation(Evaluate = true);
  parameter Integer conv_bus[N] = fill(1, N) "Bus of converter k, 1..M (structural)" annotation(Evaluate = true);
  parameter Real Rb[M](each unit = "1") = fill(0.000941224, M) "Resistance of the branch from the parent of bus m to bus m (p.u.)";
  parameter Real Xb[M](each unit = "1") = fill(0.00269306, M) "Reactance of the branch from the parent of bus m to bus m (p.u.)";
  parameter Real Rt[N](each unit = "1") = fill(0.002, N) "Resistance from the bus of converter k to its terminal (p.u.)";
  parameter Real Xt[N](each unit = "1") = fill(0.05, N) "Reactance from the bus of converter k to its terminal (p.u.)";
  input Real u0_re(start = 1) "Voltage at the grid-connection point, real part (p.u.)";
  input Real u0_im(start = 0) "Voltage at the grid-connection point, imaginary part (p.u.)";
  input Real i_re[N](each start = 0) "Current of converter k, real part (p.u.)";
  input Real i_im[N](each start = 0) "Current of converter k, imaginary part (p.u.)";
  output Real u_re[N] "Terminal voltage of converter k, real part (p.u.)" annotation(__GridSync(dependencies = "all"));
  output Real u_im[N] "Terminal voltage of converter k, imaginary part (p.u.)" annotation(__GridSync(dependencies = "all"));
  output Real i0_re "Total current into the grid-connection point, real part (p.u.)";
  output Real i0_im "Total current into the grid-connection point, imaginary part (p.u.)";
  output Real ub_re[M] "Voltage of bus m, real part (p.u.)" annotation(__GridSync(dependencies = "all"));
  output Real ub_im[M] "Voltage of bus m, imaginary part (p.u.)" annotation(__GridSync(dependencies = "all"));
protected
  Real ib_re[M] "Current of the branch into bus m (every converter of its subtree), real part (p.u.)";
  Real ib_im[M] "Current of the branch into bus m, imaginary part (p.u.)";
equation
  for m in 1:M loop
    assert(bus_parent[m] >= 0 and bus_parent[m] < m, "CollectorNetwork: every bus_parent[m] must satisfy 0 <= bus_parent[m] < m (0 = grid-connection point, parents numbered before their children)");
  end for;
  for k in 1:N loop
    assert(conv_bus[k] >= 1 and conv_bus[k] <= M, "CollectorNetwork: every conv_bus[k] must be a bus, 1 <= conv_bus[k] <= M");
  end for;
  // Bus voltages from the grid-connection point down (parents first), then the terminals.
  for m in 1:M loop
    ub_re[m] = (if bus_parent[m] == 0 then u0_re else ub_re[bus_parent[m]]) + Rb[m]*ib_re[m] - Xb[m]*ib_im[m];
    ub_im[m] = (if bus_parent[m] == 0 then u0_im else ub_im[bus_parent[m]]) + Rb[m]*ib_im[m] + Xb[m]*ib_re[m];
  end for;
  for k in 1:N loop
    u_re[k] = ub_re[conv_bus[k]] + Rt[k]*i_re[k] - Xt[k]*i_im[k];
    u_im[k] = ub_im[conv_bus[k]] + Rt[k]*i_im[k] + Xt[k]*i_re[k];
  end for;
algorithm
  // Branch currents: each converter into its bus, then every bus into its parent, from the
  // leaves up (children have larger numbers than their parents).
  for m in 1:M loop
    ib_re[m] := 0;
    ib_im[m] := 0;
  end for;
  for k in 1:N loop
    ib_re[conv_bus[k]] := ib_re[conv_bus[k]] + i_re[k];
    ib_im[conv_bus[k]] := ib_im[conv_bus[k]] + i_im[k];
  end for;
  i0_re := 0;
  i0_im := 0;
  for m in M:-1:1 loop
    if bus_parent[m] == 0 then
      i0_re := i0_re + ib_re[m];
      i0_im := i0_im + ib_im[m];
    else
      ib_re[bus_parent[m]] := ib_re[bus_parent[m]] + ib_re[m];
      ib_im[bus_parent[m]] := ib_im[bus_parent[m]] + ib_im[m];
    end if;
  end for;
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-4), __GridSync(maxStep = 1e-4));
end CollectorNetwork;
