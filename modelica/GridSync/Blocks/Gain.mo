within GridSync.Blocks;
block Gain "y = k*u"
  parameter Real k = 1 "Gain";
  RealInput u;
  RealOutput y;
equation
  y = k*u;
end Gain;
