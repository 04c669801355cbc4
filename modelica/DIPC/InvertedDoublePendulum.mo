within DIPC;
model InvertedDoublePendulum "Double inverted pendulum on a cart: links measured from the upward vertical"
  extends CartDoublePendulum(final up = 1);
  annotation(experiment(StartTime = 0, StopTime = 3, Tolerance = 1e-8, Interval = 0.01),
    Documentation(info = "<html><p>The upright equilibrium theta1 = theta2 = 0 is unstable.</p></html>"));
end InvertedDoublePendulum;
