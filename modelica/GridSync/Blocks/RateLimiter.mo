within GridSync.Blocks;
block RateLimiter "y tracks u with time constant Td, its rate limited to [Falling, Rising]"
  parameter Real Rising = 1 "Largest rate of rise (1/s, > 0)";
  parameter Real Falling = -Rising "Largest rate of fall (1/s, < 0)";
  parameter Real Td(unit = "s", min = 0) = 1e-3 "Tracking time constant below the limits (> 0)";
  parameter Real y_start = 0 "Output at the start";
  RealInput u;
  RealOutput y(start = y_start);
equation
  assert(Td > 0, "RateLimiter: Td must be > 0");
  der(y) = max(min((u - y)/Td, Rising), Falling);
end RateLimiter;
