within GridSync.Examples;
model VSC_LPF_PLL "Grid-following converter as a block diagram: SRF-PLL with a first-order low-pass filter on u_q, first-order current control, fault ride-through by voltage hysteresis"
  // PLL
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency";
  parameter Real kp(unit = "rad/s") = 150 "PLL proportional gain (rad/s per p.u. of u_q)";
  parameter Real ki(unit = "rad/s2") = 2500 "PLL integral gain (rad/s2 per p.u. of u_q)";
  parameter Real delta0(unit = "rad") = 0 "Initial PLL angle";
  parameter Real x0(unit = "rad/s") = 0 "Initial PLL integrator state";
  parameter Real T_lpf(unit = "s", min = 0) = 2e-3 "Time constant of the low-pass filter on u_q (> 0)";
  // current control
  parameter Real Tc(unit = "s", min = 0) = 0.24e-3 "Time constant of the current-control lag (> 0)";
  parameter Real I_max(unit = "1", min = 0) = 1.2 "Current rating: limit of each current reference (p.u.)";
  parameter Real id_normal(unit = "1") = 1.0 "Active current reference in normal operation (p.u.)";
  parameter Real iq_normal(unit = "1") = 0.0 "Reactive current reference in normal operation (p.u.)";
  parameter Real id_fault(unit = "1") = 0.0 "Active current reference during fault ride-through (p.u.)";
  parameter Real iq_fault(unit = "1") = -1.0 "Reactive current reference during fault ride-through (p.u.)";
  // fault ride-through
  parameter Real u_frt_enter(unit = "1") = 0.9 "Fault ride-through starts when u_mag falls below this (p.u.)";
  parameter Real u_frt_exit(unit = "1") = 0.92 "Fault ride-through ends when u_mag rises above this (p.u.)";
  GridSync.Blocks.RealInput u_re(start = 1) "Terminal voltage, real part (p.u., grid frame)";
  GridSync.Blocks.RealInput u_im(start = 0) "Terminal voltage, imaginary part (p.u., grid frame)";
  GridSync.Blocks.RealOutput i_re "Injected current, real part (p.u., grid frame)";
  GridSync.Blocks.RealOutput i_im "Injected current, imaginary part (p.u., grid frame)";
  GridSync.Blocks.RealOutput f_pll(unit = "Hz") "PLL frequency";
  GridSync.Blocks.RealOutput delta(unit = "rad") "PLL angle: lead of the PLL frame over the grid frame (not wrapped)";
  GridSync.Blocks.RealOutput u_d "Terminal voltage, d component in the PLL frame (p.u.)";
  GridSync.Blocks.RealOutput u_q "Terminal voltage, q component in the PLL frame (p.u.), before the filter";
  GridSync.Blocks.RealOutput u_mag "Terminal voltage magnitude (p.u.)";
  GridSync.Blocks.RealOutput i_d "Current, d component in the PLL frame (p.u.)";
  GridSync.Blocks.RealOutput i_q "Current, q component in the PLL frame (p.u.)";
  GridSync.Blocks.RealOutput frt "1 during fault ride-through, else 0";
  GridSync.Blocks.RealOutput uq_f "u_q after the low-pass filter: the PLL's input (p.u.)";
  GridSync.Blocks.Park park;
  GridSync.Blocks.FirstOrder lpf(T = T_lpf);
  GridSync.Blocks.SRFPLL pll(f_nom = f_nom, kp = kp, ki = ki, delta0 = delta0, x0 = x0);
  GridSync.Blocks.Gain dip(k = -1) "-u_mag: the hysteresis switches on when it rises above -u_frt_enter";
  GridSync.Blocks.Hysteresis detect(uLow = -u_frt_exit, uHigh = -u_frt_enter);
  GridSync.Blocks.Limiter lim_d(uMax = I_max);
  GridSync.Blocks.Limiter lim_q(uMax = I_max);
  GridSync.Blocks.FirstOrder lag_d(T = Tc, y_start = id_normal);
  GridSync.Blocks.FirstOrder lag_q(T = Tc, y_start = iq_normal);
  GridSync.Blocks.InversePark inv;
equation
  connect(u_re, park.re);
  connect(u_im, park.im);
  connect(pll.delta, park.theta);
  connect(park.d, u_d);
  connect(park.q, u_q);
  // the PLL sees u_q through the low-pass filter
  connect(park.q, lpf.u);
  connect(lpf.y, uq_f);
  connect(lpf.y, pll.u_q);
  connect(pll.delta, delta);
  connect(pll.f, f_pll);
  u_mag = sqrt(u_re*u_re + u_im*u_im);
  dip.u = u_mag;
  connect(dip.y, detect.u);
  frt = if detect.y then 1.0 else 0.0;
  // current references, rating, current-control lag, back to the grid frame
  lim_d.u = if detect.y then id_fault else id_normal;
  lim_q.u = if detect.y then iq_fault else iq_normal;
  connect(lim_d.y, lag_d.u);
  connect(lim_q.y, lag_q.u);
  connect(lag_d.y, i_d);
  connect(lag_q.y, i_q);
  connect(lag_d.y, inv.d);
  connect(lag_q.y, inv.q);
  connect(pll.delta, inv.theta);
  connect(inv.re, i_re);
  connect(inv.im, i_im);
  annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-4), __GridSync(maxStep = 5e-5));
end VSC_LPF_PLL;
