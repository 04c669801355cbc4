package LibrarySuiteTiny "Two examples for the MSL runner's tests: the same decay at two rates"
  model Decay "x' = -x, x(0) = 1: x = exp(-t)"
    Real x(start = 1, fixed = true);
  equation
    der(x) = -x;
    annotation(experiment(StopTime = 1, Interval = 0.01, Tolerance = 1e-8));
  end Decay;

  model DecayTooFast "x' = -1.1 x, x(0) = 1: leaves the tube of exp(-t) within 0.05 s"
    Real x(start = 1, fixed = true);
  equation
    der(x) = -1.1*x;
    annotation(experiment(StopTime = 1, Interval = 0.01, Tolerance = 1e-8));
  end DecayTooFast;
end LibrarySuiteTiny;
