within ModifierScope;
model ArrayTwoLevel "middle.g = g = 3, then middle.rates.v = {middle.g, -middle.g} = {3, -3}"
  parameter Real g = 3.0 "Reference speed, in m/s";
  ArrayMiddle middle(g = g) "Passes 3 m/s on";
  output Real first = middle.rates.x[1] "Position of the innermost x[1], in m";
  output Real second = middle.rates.x[2] "Position of the innermost x[2], in m";
end ArrayTwoLevel;
