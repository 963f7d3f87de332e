within GridSync.Blocks;
block Hysteresis "y becomes true when u rises above uHigh and false when u falls below uLow (both located as state events)"
  parameter Real uLow = 0 "Switch-off threshold";
  parameter Real uHigh = 1 "Switch-on threshold (>= uLow)";
  RealInput u;
  BooleanOutput y(start = false);
equation
  assert(uHigh >= uLow, "Hysteresis: uHigh must be >= uLow");
  y = not pre(y) and u > uHigh or pre(y) and u >= uLow;
end Hysteresis;
