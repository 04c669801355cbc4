within CompilerTests;
model Arrays "Arrays of one and two dimensions, for loops, each, sum and size"
  parameter Integer n = 4;
  parameter Real k[n] = {1, 2, 3, 4} "Decay rates";
  parameter Real c[2, 3] = [1, 2, 3; 4, 5, 6];
  Real x[n](each start = 1, each fixed = true);
  Real q[2, 3](start = c, each fixed = true);
  output Real total "Sum of x";
  output Real corner;
equation
  for i in 1:n loop
    der(x[i]) = -k[i]*x[i];
  end for;
  for i in 1:2 loop
    for j in 1:3 loop
      der(q[i, j]) = -(i + j)*q[i, j];
    end for;
  end for;
  total = sum(x) + size(x, 1) - n;
  corner = q[2, 3];
end Arrays;
