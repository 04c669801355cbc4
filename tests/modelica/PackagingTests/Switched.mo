within PackagingTests;
model Switched "Integer and Boolean parameters and an Integer input: x' = -(n + boost) x while enabled, else 0"
  parameter Integer n(min = 1, max = 4) = 2 "Decay rate, in 1/s";
  parameter Boolean enabled = true "Whether x decays";
  input Integer boost(start = 0, min = 0, max = 2) "Added to the decay rate, in 1/s";
  output Real x(start = 1, fixed = true) "Decaying quantity";
equation
  der(x) = if enabled then -(n + boost)*x else 0;
end Switched;
