within ModifierScope;
model ArrayEach "rates.x(each start = g): each element starts at the enclosing g = 3, not rates.g = 1"
  parameter Real g = 3.0 "Start position, in m";
  Rates rates(v = {g, 2*g}, x(each start = g)) "Starts at {3, 3} m, moves at {3, 6} m/s";
  output Real first = rates.x[1] "Position of rates.x[1], in m";
  output Real second = rates.x[2] "Position of rates.x[2], in m";
end ArrayEach;
