within ModifierScope;
model TwoLevel "middle.g = g = 3, then middle.body.g = middle.g = 3"
  parameter Real g = 3.0 "Acceleration, in m/s2";
  Middle middle(g = g) "Passes 3 m/s2 on";
  output Real v = middle.body.v "Speed of the innermost body, in m/s";
end TwoLevel;
