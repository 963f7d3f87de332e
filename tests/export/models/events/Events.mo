package Events "State events and pre() of continuous variables (tests/export/test_state_events.py)"
  model Ball "Bouncing ball: reinit with pre(v) at the located impact"
    parameter Real e = 0.8 "Coefficient of restitution";
    parameter Real g = 9.81;
    Real h(start = 1.0, fixed = true);
    Real v(start = 0.0, fixed = true);
    output Real height;
    output Integer bounces(start = 0);
    output Real t_bounce(start = -1);
    output Real v_impact(start = 0);
  equation
    der(h) = v;
    der(v) = -g;
    height = h;
    when h <= 0 then
      reinit(v, -e*pre(v));
      bounces = pre(bounces) + 1;
      t_bounce = time;
      v_impact = pre(v);
    end when;
    annotation(experiment(StartTime = 0, StopTime = 3, Interval = 1e-2), __GridSync(maxStep = 1e-3));
  end Ball;

  model Square "x = t^2: when x > 0.5 fires at sqrt(0.5)"
    Real x(start = 0);
    Boolean high;
    output Real t_when(start = -1);
    output Real t_edge(start = -1);
  equation
    der(x) = 2*time;
    high = x > 0.5;
    when x > 0.5 then
      t_when = time;
    end when;
    when edge(high) then
      t_edge = time;
    end when;
    annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-2), __GridSync(maxStep = 1e-3));
  end Square;

  model SquareAlgorithm "x = t^2: an algorithm sets an Integer from x > 0.5; located too"
    Real x(start = 0);
    Integer level;
    output Real t_level(start = -1);
  equation
    der(x) = 2*time;
    when level == 1 then
      t_level = time;
    end when;
  algorithm
    level := 0;
    if x > 0.5 then
      level := 1;
    end if;
    annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-2), __GridSync(maxStep = 1e-3));
  end SquareAlgorithm;

  model SquareNoEvent "x = t^2: when noEvent(x > 0.5) fires at the next internal step boundary"
    Real x(start = 0);
    output Real t_noevent(start = -1);
  equation
    der(x) = 2*time;
    when noEvent(x > 0.5) then
      t_noevent = time;
    end when;
    annotation(experiment(StartTime = 0, StopTime = 1, Interval = 1e-2), __GridSync(maxStep = 1e-3));
  end SquareNoEvent;

  model PreInEquation "pre() of a continuous variable outside a when-clause"
    Real x(start = 1);
    output Real y;
  equation
    der(x) = -x;
    y = pre(x);
  end PreInEquation;
end Events;
