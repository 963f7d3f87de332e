within GridSync.Blocks;
block Park "Grid-frame phasor (re, im) to the frame rotated by theta: d + j q = (re + j im) exp(-j theta)"
  RealInput re;
  RealInput im;
  RealInput theta(unit = "rad");
  RealOutput d;
  RealOutput q;
equation
  d = re*cos(theta) + im*sin(theta);
  q = -re*sin(theta) + im*cos(theta);
end Park;
