within PackagingTests;
model NoStates "An algebraic gain, no state: y = gain u"
  parameter Real gain = 2 "Gain";
  input Real u(start = 1) "Input";
  output Real y "Output";
equation
  y = gain*u;
end NoStates;
