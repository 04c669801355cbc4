within DIPC;
model GantryDoublePendulum "Double-pendulum gantry crane: links hang from the cart, measured from the downward vertical"
  extends CartDoublePendulum(final up = -1);
  annotation(experiment(StartTime = 0, StopTime = 10, Tolerance = 1e-8, Interval = 0.01),
    Documentation(info = "<html><p>The hanging equilibrium theta1 = theta2 = 0 is stable; this is the
hand derivation's case of reversed gravity.</p></html>"));
end GantryDoublePendulum;
