within CompilerTests;
model InitialGuess "An initial equation with two roots: the start value set picks the one Newton finds"
  parameter Real u = 4;
  Real x(start = 1) "x^2 = u: the positive root from a positive start value, the negative one from a negative";
initial equation
  x^2 = u;
equation
  der(x) = -x;
end InitialGuess;
