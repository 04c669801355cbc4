within CompilerTests;
model Assertion "A failing assert rejects the step"
  parameter Real limit = 1.5;
  output Real x(start = 0, fixed = true);
equation
  der(x) = 1;
  assert(x < limit, "x exceeded its limit");
end Assertion;
