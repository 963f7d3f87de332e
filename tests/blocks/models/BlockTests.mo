package BlockTests "Block diagrams wired with connect (tests/blocks/test_blocks.py)"
  model Chain "u -> gain 2 -> first-order lag (T = 0.1 s) -> limiter 1.5 -> y; hysteresis (0.5, 1.0) on the lag output"
    GridSync.Blocks.RealInput u(start = 1);
    GridSync.Blocks.RealOutput y;
    GridSync.Blocks.RealOutput x;
    GridSync.Blocks.BooleanOutput on;
    output Real t_on(start = -1);
    output Real t_off(start = -1);
    GridSync.Blocks.Gain g(k = 2);
    GridSync.Blocks.FirstOrder lag(T = 0.1);
    GridSync.Blocks.Limiter lim(uMax = 1.5);
    GridSync.Blocks.Hysteresis hys(uLow = 0.5, uHigh = 1.0);
  equation
    connect(u, g.u);
    connect(g.y, lag.u);
    connect(lag.y, lim.u);
    connect(lim.y, y);
    connect(lag.y, x);
    connect(lag.y, hys.u);
    connect(hys.y, on);
    when on then
      t_on = time;
    end when;
    when not on then
      t_off = time;
    end when;
    annotation(__GridSync(maxStep = 1e-3));
  end Chain;

  model Controls "PI with anti-windup and reset, rate limiter, sample-and-hold, weighted sum"
    GridSync.Blocks.RealInput e(start = 1);
    GridSync.Blocks.BooleanInput rst(start = false);
    GridSync.Blocks.RealOutput y_pi;
    GridSync.Blocks.RealOutput x_pi;
    GridSync.Blocks.RealOutput y_rate;
    GridSync.Blocks.RealOutput y_held;
    GridSync.Blocks.RealOutput y_sum;
    GridSync.Blocks.PI pi(kp = 1, ki = 10, yMax = 2, x_reset = 0.25);
    GridSync.Blocks.RateLimiter rate(Rising = 2, Td = 1e-3);
    GridSync.Blocks.SampleHold hold(samplePeriod = 0.1);
    GridSync.Blocks.Add add(k1 = 3, k2 = -1);
  equation
    connect(e, pi.u);
    connect(rst, pi.reset);
    connect(pi.y, y_pi);
    x_pi = pi.x;
    connect(e, rate.u);
    connect(rate.y, y_rate);
    hold.u = time;
    connect(hold.y, y_held);
    connect(e, add.u1);
    connect(rate.y, add.u2);
    connect(add.y, y_sum);
    annotation(__GridSync(maxStep = 1e-3));
  end Controls;

  block Fan "y[k] = k*u, an array of output connectors"
    GridSync.Blocks.RealInput u;
    GridSync.Blocks.RealOutput y[3];
  equation
    for k in 1:3 loop
      y[k] = k*u;
    end for;
  end Fan;

  block Nested "connects inside a sub-component: u -> gain 3 -> lag (T = 0.2 s) -> y"
    GridSync.Blocks.RealInput u;
    GridSync.Blocks.RealOutput y;
    GridSync.Blocks.Gain g(k = 3);
    GridSync.Blocks.FirstOrder lag(T = 0.2);
  equation
    connect(u, g.u);
    connect(g.y, lag.u);
    connect(lag.y, y);
  end Nested;

  model Outer "arrays of connectors in a for-loop, and a sub-component wired inside with connect"
    GridSync.Blocks.RealInput u(start = 2);
    GridSync.Blocks.RealOutput z[3];
    GridSync.Blocks.RealOutput w;
    Fan fan;
    Nested sub;
  equation
    connect(u, fan.u);
    for k in 1:3 loop
      connect(fan.y[k], z[k]);
    end for;
    connect(fan.y[1], sub.u);
    connect(sub.y, w);
    annotation(__GridSync(maxStep = 1e-3));
  end Outer;
end BlockTests;
