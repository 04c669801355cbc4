within CompilerTests;
model MathFunctions "Every built-in elementary function, ^, min, max, abs and sign"
  output Real y(start = 0.3, fixed = true);
equation
  der(y) = -y^3 + 0.1*(sin(y) + cos(y) + tan(y/4) + asin(y/4) + acos(y/4) + atan(y) + atan2(y, 2)
    + sinh(y) + cosh(y) + tanh(y) + exp(-y) + log(2 + y) + log10(2 + y) + sqrt(1 + y*y))
    - 0.2*max(y, 0.1) + 0.1*min(y, 0.2) + 0.05*abs(y)*sign(y - 0.1);
end MathFunctions;
