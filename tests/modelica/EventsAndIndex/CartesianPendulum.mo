within EventsAndIndex;
model CartesianPendulum "Point mass on a massless rod in Cartesian coordinates: x^2 + y^2 = L^2 with the rod force as multiplier (index 3)"
  parameter Real m(unit = "kg", min = 0) = 1 "Mass";
  parameter Real L(unit = "m", min = 0) = 1.5 "Length of the rod";
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration, along -y";
  output Real x(unit = "m", start = 0.75, stateSelect = StateSelect.prefer) "Horizontal position (start: 30 degrees out)";
  output Real y(unit = "m", start = -1.299) "Vertical position, negative below the pivot (the branch Newton starts on)";
  Real vx(unit = "m/s", start = 0, stateSelect = StateSelect.prefer) "Horizontal velocity";
  Real vy(unit = "m/s") "Vertical velocity";
  Real lambda(unit = "N/m") "Rod force per unit length, pulling towards the pivot";
equation
  vx = der(x);
  vy = der(y);
  m*der(vx) = -lambda*x;
  m*der(vy) = -lambda*y - m*g;
  x^2 + y^2 = L^2;
  annotation(experiment(StartTime = 0, StopTime = 5, Tolerance = 1e-10, Interval = 0.01));
end CartesianPendulum;
