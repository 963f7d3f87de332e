within GridSync.Blocks;
block InversePark "Rotated-frame phasor (d, q) to the grid frame: re + j im = (d + j q) exp(j theta)"
  RealInput d;
  RealInput q;
  RealInput theta(unit = "rad");
  RealOutput re;
  RealOutput im;
equation
  re = d*cos(theta) - q*sin(theta);
  im = d*sin(theta) + q*cos(theta);
end InversePark;
