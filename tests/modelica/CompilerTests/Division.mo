within CompilerTests;
model Division "Damped pendulum: division and parameters in the right-hand side"
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration";
  parameter Real L(unit = "m") = 2 "Length";
  parameter Real d(unit = "1/s") = 0.3 "Damping rate";
  output Real phi(unit = "rad", start = 0.5, fixed = true) "Angle";
  Real w(unit = "rad/s", start = 0, fixed = true) "Angular velocity";
equation
  der(phi) = w;
  der(w) = -g/L*sin(phi) - d*w;
end Division;
