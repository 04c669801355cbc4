within CompilerTests;
model LoopWithoutSolution "z^2 + 1 = x has no real root once x < 1: the step is rejected naming the equation"
  Real x(start = 2, fixed = true);
  Real z(start = 1);
  output Real y;
equation
  z^2 + 1 = x;
  der(x) = -1;
  y = z;
end LoopWithoutSolution;
