within GridSync.Blocks;
block FirstOrder "First-order lag: T*der(y) + y = k*u"
  parameter Real k = 1 "Gain";
  parameter Real T(unit = "s", min = 0) = 1e-3 "Time constant (> 0)";
  parameter Real y_start = 0 "Output at the start";
  RealInput u;
  RealOutput y(start = y_start);
equation
  assert(T > 0, "FirstOrder: the time constant T must be > 0");
  der(y) = (k*u - y)/T;
end FirstOrder;
