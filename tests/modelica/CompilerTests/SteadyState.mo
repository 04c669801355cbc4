within CompilerTests;
model SteadyState "Steady-state initialisation der(x) = 0"
  parameter Real u = 2;
  output Real x(start = 1);
  output Real y;
initial equation
  der(x) = 0;
  der(y) = 0;
equation
  der(x) = u - x^3;
  der(y) = x - y;
end SteadyState;
