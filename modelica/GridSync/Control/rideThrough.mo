within GridSync.Control;
function rideThrough "Fault ride-through state machine at a controller sample: it starts at a sample with u below u_enter and ends once u has stayed above u_exit for t_hold"
  input Boolean in_frt_pre "Fault ride-through active at the last sample";
  input Boolean recovering_pre "u above u_exit since t_rec_pre, in ride-through";
  input Real t_rec_pre "Time u rose above u_exit (s)";
  input Real t_frt_pre "Time ride-through started (s)";
  input Real u "Voltage magnitude the thresholds are judged on (p.u.)";
  input Real t "Time of the sample (s)";
  input Real u_enter "Ride-through starts below this (p.u.)";
  input Real u_exit "Ride-through ends once u has stayed above this for t_hold (p.u.)";
  input Real t_hold "Hold time (s)";
  input Real Ts "Controller sample period (s): t_hold is reached at the sample within Ts/2 of it";
  output Boolean in_frt = in_frt_pre "Fault ride-through active";
  output Boolean recovering = recovering_pre;
  output Real t_rec = t_rec_pre;
  output Real t_frt = t_frt_pre "Time ride-through started (s)";
algorithm
  if in_frt then
    if u > u_exit then
      if not recovering then
        recovering := true;
        t_rec := t;
      end if;
    else
      recovering := false;
    end if;
    if recovering and t - t_rec >= t_hold - 0.5*Ts then
      in_frt := false;
      recovering := false;
    end if;
  elseif u < u_enter then
    in_frt := true;
    t_frt := t;
  end if;
end rideThrough;
