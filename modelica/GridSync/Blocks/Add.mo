within GridSync.Blocks;
block Add "Weighted sum y = k1*u1 + k2*u2"
  parameter Real k1 = 1 "Weight of u1";
  parameter Real k2 = 1 "Weight of u2";
  RealInput u1;
  RealInput u2;
  RealOutput y;
equation
  y = k1*u1 + k2*u2;
end Add;
