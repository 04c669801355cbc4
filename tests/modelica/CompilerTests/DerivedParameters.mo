within CompilerTests;
model DerivedParameters "Parameter expressions, a final derived parameter and a start value given by an expression"
  parameter Real g(unit = "m/s2") = 9.81;
  parameter Real L(unit = "m") = 2;
  final parameter Real w0(unit = "rad/s") = sqrt(g/L) "Natural frequency";
  parameter Real phi0(unit = "rad") = 0.2 "Initial angle";
  output Real phi(unit = "rad", start = 2*phi0, fixed = true);
  Real w(unit = "rad/s", start = 0, fixed = true);
equation
  der(phi) = w;
  der(w) = -w0^2*sin(phi);
end DerivedParameters;
