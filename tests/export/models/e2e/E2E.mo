package E2E "models for the end-to-end exporter tests (Modelica -> FMU -> fmpy)"

  model Lag "first-order lag"
    input Real u(start = 1);
    parameter Real T(unit = "s", min = 0) = 0.5 "time constant";
    Real x(start = 0);
    output Real y;
  equation
    der(x) = (u - x)/T;
    y = x;
    annotation(experiment(StartTime = 0, StopTime = 2, Interval = 0.01), __GridSync(maxStep = 1e-3));
  end Lag;

  model Oscillator "undamped oscillator: x = cos(w t)"
    parameter Real w(unit = "rad/s") = 2;
    Real x(start = 1);
    Real v(start = 0);
    output Real y;
  equation
    der(x) = w*v;
    der(v) = -w*x;
    y = x;
    annotation(__GridSync(maxStep = 1e-2));
  end Oscillator;

  model Counter "counts the instants of sample(0, period)"
    parameter Real period(unit = "s") = 1e-3;
    output Integer n(start = 0);
  equation
    when sample(0, period) then
      n = pre(n) + 1;
    end when;
  end Counter;

  model Sawtooth "der(x) = 1, reset to 0 by reinit when x exceeds 0.2505 (noEvent: seen at a step boundary)"
    Real x(start = 0);
    output Real y;
    output Integer resets(start = 0);
    output Real lastReset(start = -1);
  equation
    der(x) = 1;
    y = x;
    when noEvent(x > 0.2505) then
      reinit(x, 0);
      resets = pre(resets) + 1;
      lastReset = time;
    end when;
    annotation(__GridSync(maxStep = 1e-3));
  end Sawtooth;

  model EdgePre "edge, change, pre, event iteration, initial()"
    output Boolean b;
    output Integer m(start = 0);
    output Integer k(start = 0);
    output Integer last(start = 0);
    output Integer k0(start = 0);
    output Integer changes(start = 0);
    output Boolean flag(start = false);
  equation
    b = time > 0.25;
    when edge(b) then
      m = pre(m) + 10;
    end when;
    when change(b) then
      changes = pre(changes) + 1;
    end when;
    when sample(0, 0.1) then
      k = pre(k) + 1;
      last = pre(k);
    end when;
    when k > 2 then
      flag = true;
    end when;
    when initial() then
      k0 = 5;
    end when;
    annotation(__GridSync(maxStep = 0.01));
  end EdgePre;

  model Feedthrough "y1 feeds u1 through, y2 only the state, y3 both inputs"
    input Real u1(unit = "A", start = 0);
    input Real u2(unit = "A", start = 1);
    parameter Real k = 2 "gain";
    Real x(unit = "V", start = 0);
    output Real y1(unit = "V");
    output Real y2(unit = "V");
    output Real y3;
  equation
    der(x) = u2 - x;
    y1 = k*u1 + x;
    y2 = x;
    y3 = u1*u2;
  end Feedthrough;

  model Machine "initial angle from a parameter, output read in initialization mode"
    input Real u(start = 0);
    parameter Real delta0(min = -4, max = 4) = 0.1;
    parameter Real gain = 1;
    parameter Real g2 = 2*gain;
    Real x;
    output Real y;
  initial equation
    x = delta0;
  equation
    der(x) = 0;
    y = sin(x) + g2*u;
  end Machine;

  function clamp "limit x to [lo, hi]"
    input Real x;
    input Real lo;
    input Real hi;
    output Real y;
  algorithm
    y := x;
    if y < lo then
      y := lo;
    elseif y > hi then
      y := hi;
    end if;
  end clamp;

  model LagBase "a lag with parameters to modify"
    parameter Real T = 1;
    parameter Real K = 1;
    input Real u(start = 0);
    Real x(start = 0);
  equation
    der(x) = (K*u - x)/T;
  end LagBase;

  model Composition "extends + modifiers, sub-components, arrays with for loops, a function"
    extends LagBase(T = 0.2, K = 2);
    parameter Integer N = 5;
    parameter Real a = 1;
    parameter Real b = 2*a "depends on a";
    parameter Real w[N] = fill(3, N);
    LagBase stage(T = 0.1, K = b);
    Real z[N];
    output Real total;
    output Real limited;
    output Real xs;
  equation
    stage.u = x;
    for i in 1:N loop
      z[i] = w[i]*stage.x;
    end for;
    total = sum(z);
    limited = clamp(total, -1, 1);
    xs = stage.x;
  end Composition;

  model Guarded "a failed assert and a NaN derivative are FMU errors"
    input Real u(start = 1);
    Real x(start = 0);
    output Real y;
  equation
    der(x) = sqrt(u);
    y = x;
    assert(x < 0.5, "x must stay below 0.5");
  end Guarded;

end E2E;
