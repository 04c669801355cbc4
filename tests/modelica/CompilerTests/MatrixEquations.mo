within CompilerTests;
model MatrixEquations "der(x) = A*x + B*u as one vector equation, with identity, zeros, ones and fill"
  parameter Real A[2, 2] = [0, 1; -4, -0.4];
  parameter Real B[2] = {0, 1};
  input Real u(start = 0.5);
  Real x[2](start = {1, 0}, each fixed = true);
  output Real y[2];
  output Real s;
equation
  der(x) = A*x + B*u + zeros(2);
  y = identity(2)*x + fill(0.5, 2);
  s = ones(2)*x;
end MatrixEquations;
