within CompilerTests;
model Conditionals "If-expressions, an if-equation with elseif, noEvent, smooth and homotopy"
  Real x(start = 0, fixed = true);
  Real v(start = 2, fixed = true);
  output Real friction "Saturated viscous friction";
  output Real spring;
equation
  der(x) = v;
  der(v) = -friction - spring;
  spring = homotopy(actual = if x > 0 then 3*x else x, simplified = 0);
  if noEvent(v > 1) then
    friction = 1;
  elseif noEvent(v > -1) then
    friction = smooth(0, v);
  else
    friction = -1;
  end if;
end Conditionals;
