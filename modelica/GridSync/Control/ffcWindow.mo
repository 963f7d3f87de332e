within GridSync.Control;
function ffcWindow "FFC-PLL offset estimation (eq. 16-17) at a controller sample during ride-through with method 5: from a start, track the largest and smallest u_q until the PLL angle has slipped by window; the estimate is then their mean"
  input Boolean tracking_pre "Tracking at the last sample";
  input Boolean start "Start tracking at this sample (only read when not tracking)";
  input Real delta_ref_pre "PLL angle when tracking started (rad)";
  input Real uq_max_pre "Largest u_q so far (p.u.)";
  input Real uq_min_pre "Smallest u_q so far (p.u.)";
  input Real a_pre "Last estimate (p.u.)";
  input Real delta "PLL angle (rad)";
  input Real u_q "Terminal voltage, q component in the PLL frame (p.u.)";
  input Real window "PLL angle slip over which the extrema are tracked (rad)";
  output Boolean tracking = tracking_pre "Tracking after this sample";
  output Boolean done = false "The window completed at this sample: a is the new estimate";
  output Real delta_ref = delta_ref_pre;
  output Real uq_max = uq_max_pre;
  output Real uq_min = uq_min_pre;
  output Real a = a_pre "Offset estimate (p.u.; the last one is kept)";
algorithm
  if tracking then
    uq_max := max(uq_max, u_q);
    uq_min := min(uq_min, u_q);
    if abs(delta - delta_ref) >= window then
      a := 0.5*(uq_max + uq_min);
      tracking := false;
      done := true;
    end if;
  elseif start then
    tracking := true;
    delta_ref := delta;
    uq_max := u_q;
    uq_min := u_q;
  end if;
end ffcWindow;
