within CompilerTests;
model NonlinearLoop "A nonlinear algebraic loop: Kepler's equation z - e*sin(z) = x, torn to one Newton unknown"
  parameter Real e = 0.5 "Eccentricity";
  Real x(start = 1, fixed = true);
  Real z(start = 1) "Eccentric anomaly: Newton's first guess is the start value";
  Real s "Torn off: explicit once z is known";
  output Real y;
equation
  z - e*sin(z) = s;
  s = x;
  der(x) = -0.5*z;
  y = z^2;
end NonlinearLoop;
