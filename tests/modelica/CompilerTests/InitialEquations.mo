within CompilerTests;
model InitialEquations "initial equation (nonlinear) and fixed = true on an algebraic variable"
  parameter Real k = 2;
  Real x(start = 1) "Solved from x^3 + x = 30 at the start";
  Real v;
  output Real e(start = 1, fixed = true) "Fixed at the start: x + v = 1";
initial equation
  x^3 + x = 30;
equation
  der(x) = v;
  der(v) = -k*x;
  e = x + v;
end InitialEquations;
