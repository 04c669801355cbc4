within CompilerTests;
model InitialSensitivities "Every kind of initial unknown at once: a calculated parameter, a start expression, an initial equation in an exact start value, a start expression and a calculated parameter, and a nonlinear loop downstream"
  parameter Real a = 1.5;
  parameter Real b = 0.5;
  final parameter Real c = a*b + 1 "Calculated parameter";
  Real x1(start = 0.3, fixed = true) "Exact start value";
  Real x2(start = a + b, fixed = true) "Start expression";
  Real x3(start = 1) "Solved from the initial equation";
  Real z(start = 0.5) "Unknown of the loop z + b*sin(z) = x3";
  output Real y;
initial equation
  x3^3 + c*x3 = x1 + x2;
equation
  der(x1) = x3 - x1;
  der(x2) = -b*x2;
  der(x3) = -z;
  z + b*sin(z) = x3;
  y = z*x2 + c;
end InitialSensitivities;
