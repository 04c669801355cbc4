within PackagingTests;
model NoOutputs "A state and an input, no output: x' = y - x"
  input Real y(start = 0) "Driving input";
  Real x(start = 1, fixed = true) "Lagging state";
equation
  der(x) = y - x;
end NoOutputs;
