within ModifierScope;
model ArraySubscripts "Subscripted names in modifiers and bindings keep their subscripts (w[2] is not w)"
  parameter Real w[2] = {3.0, 4.0} "Speeds, in m/s";
  Rates rates(v = {w[2], w[1]}) "Moves at {4, 3} m/s";
  Rates crossed(v = {rates.v[2], 2*rates.v[1]}) "Moves at {3, 8} m/s: subscripted names of a component";
  output Real first = rates.x[1] "Position of rates.x[1], in m";
  output Real second = rates.x[2] "Position of rates.x[2], in m";
  output Real crossedFirst = crossed.x[1] "Position of crossed.x[1], in m";
  output Real crossedSecond = 2*crossed.x[2] "Twice the position of crossed.x[2], in m";
end ArraySubscripts;
