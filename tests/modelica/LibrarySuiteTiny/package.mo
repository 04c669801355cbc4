package LibrarySuiteTiny "Models for the library runners' tests: one decay at two rates, an assert that fails"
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
  model AssertLate "x = t fails its assert from t = 0.5 on: a run that must stop there"
    Real x(start = 0, fixed = true);
  equation
    der(x) = 1;
    assert(x < 0.5, "x passed 0.5");
    annotation(experiment(StopTime = 1, Interval = 0.01));
  end AssertLate;
end LibrarySuiteTiny;
