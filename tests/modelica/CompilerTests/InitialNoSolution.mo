within CompilerTests;
model InitialNoSolution "An initial equation without a real solution: initialisation must fail, naming it"
  output Real x(start = 1);
initial equation
  x^2 + 1 = 0;
equation
  der(x) = -x;
end InitialNoSolution;
