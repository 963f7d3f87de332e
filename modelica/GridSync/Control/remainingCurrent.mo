within GridSync.Control;
function remainingCurrent "The other current limited to what the current with priority leaves of the rating"
  input Real i_priority "The current with priority, already limited (p.u.)";
  input Real i "Current reference (p.u.)";
  input Real I_max "Current rating (p.u.)";
  output Real y "i limited to +-sqrt(I_max^2 - i_priority^2) (p.u.)";
algorithm
  y := max(-sqrt(max(I_max*I_max - i_priority*i_priority, 0.0)), min(sqrt(max(I_max*I_max - i_priority*i_priority, 0.0)), i));
end remainingCurrent;
