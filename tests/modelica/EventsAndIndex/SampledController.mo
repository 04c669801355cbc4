within EventsAndIndex;
model SampledController "A first-order plant under a proportional controller sampled with a zero-order hold (sample, pre)"
  parameter Real a(unit = "1/s") = 1 "Decay rate of the plant";
  parameter Real k(unit = "1/s") = 2 "Controller gain";
  parameter Real r(unit = "1") = 1 "Set point";
  parameter Real period(unit = "s") = 0.1 "Sampling period";
  output Real x(unit = "1", start = 0, fixed = true) "Plant output";
  discrete Real u(unit = "1/s", start = 0) "Held control input";
equation
  der(x) = -a*x + u;
  when sample(0, period) then
    u = k*(r - pre(x));
  end when;
  annotation(experiment(StartTime = 0, StopTime = 2, Tolerance = 1e-10, Interval = 0.01));
end SampledController;
