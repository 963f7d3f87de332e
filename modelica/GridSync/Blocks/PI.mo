within GridSync.Blocks;
block PI "PI controller y = kp*u + x, der(x) = ki*u, output limited to [yMin, yMax] with anti-windup; x set to x_reset when reset becomes true"
  parameter Real kp = 1 "Proportional gain";
  parameter Real ki = 1 "Integral gain (1/s)";
  parameter Real yMax = 1e10 "Upper output limit";
  parameter Real yMin = -yMax "Lower output limit";
  parameter Real x_start = 0 "Integrator state at the start";
  parameter Real x_reset = 0 "Integrator state after a reset";
  RealInput u "Control error";
  BooleanInput reset "Integrator reset at its rising edge";
  RealOutput y;
  Real x(start = x_start) "Integrator state";
  Real v "Output before the limits";
equation
  v = kp*u + x;
  y = min(max(v, yMin), yMax);
  // anti-windup by conditional integration: frozen while the output is limited and u pushes further
  der(x) = if v > yMax and u > 0 or v < yMin and u < 0 then 0 else ki*u;
  when reset then
    reinit(x, x_reset);
  end when;
end PI;
