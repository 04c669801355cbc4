within PackagingTests;
model Switched "Integer and Boolean parameters: x' = -n x while enabled, else x' = 0"
  parameter Integer n(min = 1, max = 4) = 2 "Decay rate, in 1/s";
  parameter Boolean enabled = true "Whether x decays";
  output Real x(start = 1, fixed = true) "Decaying quantity";
equation
  der(x) = if enabled then -n*x else 0;
end Switched;
