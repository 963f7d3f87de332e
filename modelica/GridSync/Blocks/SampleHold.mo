within GridSync.Blocks;
block SampleHold "y = u at the instants startTime + n*samplePeriod, held in between"
  parameter Real samplePeriod(unit = "s") = 1e-3 "Sample period (> 0)";
  parameter Real startTime(unit = "s") = 0 "First sample instant";
  RealInput u;
  RealOutput y(start = 0);
equation
  when sample(startTime, samplePeriod) then
    y = u;
  end when;
end SampleHold;
