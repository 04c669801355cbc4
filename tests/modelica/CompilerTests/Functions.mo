within CompilerTests;
model Functions "Modelica functions with algorithm sections: local variables, a for loop, two outputs"
  function horner "Polynomial c[1]*x^(n-1) + ... + c[n] by Horner's scheme"
    input Real x;
    input Real c[3];
    output Real y;
  protected
    Real acc;
  algorithm
    acc := 0;
    for i in 1:3 loop
      acc := acc*x + c[i];
    end for;
    y := acc;
  end horner;
  function polar "Radius and angle of (a, b)"
    input Real a;
    input Real b;
    output Real r;
    output Real phi;
  algorithm
    r := sqrt(a^2 + b^2);
    phi := atan2(b, a);
  end polar;
  Real x(start = 0.5, fixed = true);
  output Real r;
  output Real phi;
equation
  der(x) = -horner(x, {1, -0.5, 0.2});
  (r, phi) = polar(x, 1);
end Functions;
