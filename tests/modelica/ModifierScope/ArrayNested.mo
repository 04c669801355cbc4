within ModifierScope;
model ArrayNested "middle(rates(v = {g, 2*g})): the array written here, two levels up, takes this g = 3"
  parameter Real g = 3.0 "Reference speed, in m/s";
  ArrayMiddle middle(rates(v = {g, 2*g})) "Moves at {3, 6} m/s, not middle.g's {2, -2}";
  output Real first = middle.rates.x[1] "Position of the innermost x[1], in m";
  output Real second = middle.rates.x[2] "Position of the innermost x[2], in m";
end ArrayNested;
