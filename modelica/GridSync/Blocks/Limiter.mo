within GridSync.Blocks;
block Limiter "y = u limited to [uMin, uMax]"
  parameter Real uMax = 1 "Upper limit";
  parameter Real uMin = -uMax "Lower limit";
  RealInput u;
  RealOutput y;
equation
  assert(uMax >= uMin, "Limiter: uMax must be >= uMin");
  y = min(max(u, uMin), uMax);
end Limiter;
