within GridSync.Control;
function ffcAveragedTrigger "EMT: when the FFC-PLL's estimation starts. Armed t_arm after ride-through starts (the u_q kick of the current step is over), the dead zone is tested on the PLL frequency averaged over consecutive windows of t_avg from the arm time (an unbalanced fault's 100 Hz ripple averages out), and a slip is two windows in a row above it, not decaying"
  input Boolean armed_pre "Armed at the last sample";
  input Real t0_pre "Start of the averaging window (s)";
  input Real d0_pre "PLL angle at the start of the window (rad)";
  input Real f_avg_pre "|mean frequency deviation| over the last complete window (Hz)";
  input Real f_prev_pre "f_avg of the window before (Hz)";
  input Boolean may_start "Neither tracking nor applying the feed-forward";
  input Real t "Time of the sample (s)";
  input Real t_frt "Time ride-through started (s)";
  input Real delta "PLL angle (rad)";
  input Real t_arm "Arm time after ride-through starts (s)";
  input Real t_avg "Averaging window (s; Ts: the instantaneous frequency)";
  input Real dz "Dead zone (Hz)";
  input Real Ts "Controller sample period (s)";
  output Boolean trigger = false "Start the estimation at this sample";
  output Boolean armed = armed_pre;
  output Real t0 = t0_pre;
  output Real d0 = d0_pre;
  output Real f_avg = f_avg_pre;
  output Real f_prev = f_prev_pre;
algorithm
  if not armed and t - t_frt >= t_arm - 0.5*Ts then
    armed := true;
    t0 := t;
    d0 := delta;
    f_avg := 0;
  elseif armed and t - t0 >= t_avg - 0.5*Ts then
    f_prev := f_avg;
    f_avg := abs(delta - d0)/(t - t0)/(2*Modelica.Constants.pi);
    // a slip: above the dead zone in two windows in a row and not decaying (the PLL settling
    // to its equilibrium in the fault decays)
    trigger := may_start and f_avg > dz and f_prev > dz and f_avg >= f_prev;
    t0 := t;
    d0 := delta;
  end if;
end ffcAveragedTrigger;
