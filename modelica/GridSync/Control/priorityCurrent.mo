within GridSync.Control;
function priorityCurrent "The current with priority limited to the rating I_max"
  input Real i "Current reference (p.u.)";
  input Real I_max "Current rating (p.u.)";
  output Real y "i limited to [-I_max, I_max] (p.u.)";
algorithm
  y := max(-I_max, min(I_max, i));
end priorityCurrent;
