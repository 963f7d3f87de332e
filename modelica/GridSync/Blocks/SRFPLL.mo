within GridSync.Blocks;
block SRFPLL "SRF-PLL: PI on the q-axis voltage u_q, integrated to the angle delta (lead of the PLL frame over the grid frame)"
  parameter Real f_nom(unit = "Hz") = 50 "Nominal frequency";
  parameter Real kp(unit = "rad/s") = 150 "Proportional gain (rad/s per p.u. of u_q)";
  parameter Real ki(unit = "rad/s2") = 2500 "Integral gain (rad/s2 per p.u. of u_q)";
  parameter Real delta0(unit = "rad") = 0 "Initial angle";
  parameter Real x0(unit = "rad/s") = 0 "Initial integrator state";
  RealInput u_q "q-axis voltage in the PLL frame (p.u.)";
  RealOutput delta(unit = "rad", start = delta0) "PLL angle (not wrapped)";
  RealOutput w(unit = "rad/s") "Frequency deviation (rad/s)";
  RealOutput f(unit = "Hz") "PLL frequency";
  Real x(unit = "rad/s", start = x0) "Integrator state";
equation
  der(x) = ki*u_q;
  w = kp*u_q + x;
  der(delta) = w;
  f = f_nom + w/(2*Modelica.Constants.pi);
end SRFPLL;
