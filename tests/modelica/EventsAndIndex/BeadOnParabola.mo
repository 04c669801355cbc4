within EventsAndIndex;
model BeadOnParabola "Bead sliding without friction on the wire y = a x^2, in Cartesian coordinates with a constraint force"
  parameter Real m(unit = "kg", min = 0) = 0.5 "Mass of the bead";
  parameter Real a(unit = "1/m") = 0.8 "Curvature of the wire, y = a x^2";
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration, along -y";
  output Real x(unit = "m", start = 1, stateSelect = StateSelect.prefer) "Horizontal position";
  output Real y(unit = "m", start = 0.8) "Height";
  Real vx(unit = "m/s", start = 0, stateSelect = StateSelect.prefer) "Horizontal velocity";
  Real vy(unit = "m/s") "Vertical velocity";
  Real lambda(unit = "N") "Constraint force multiplier: the wire pushes along -lambda*grad(y - a x^2)";
equation
  vx = der(x);
  vy = der(y);
  m*der(vx) = lambda*2*a*x;
  m*der(vy) = -m*g - lambda;
  y = a*x^2;
  annotation(experiment(StartTime = 0, StopTime = 5, Tolerance = 1e-10, Interval = 0.01));
end BeadOnParabola;
