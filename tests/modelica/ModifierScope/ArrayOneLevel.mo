within ModifierScope;
model ArrayOneLevel "rates.v = {g, 2*g} is the enclosing g = 3, not rates.g = 1"
  parameter Real g = 3.0 "Reference speed, in m/s";
  Rates rates(v = {g, 2*g}) "Moves at {3, 6} m/s";
  Rates scaled(v = 2*{g, -g}) "Moves at {6, -6} m/s: an array inside an expression";
  output Real first = rates.x[1] "Position of rates.x[1], in m";
  output Real second = rates.x[2] "Position of rates.x[2], in m";
  output Real scaledFirst = scaled.x[1] "Position of scaled.x[1], in m";
  output Real scaledSecond = scaled.x[2] "Position of scaled.x[2], in m";
end ArrayOneLevel;
