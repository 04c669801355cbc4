within ModifierScope;
model ArrayExtended "A component of a class that extends Rates(v = {gOuter, 2*gOuter}), its gOuter set here"
  parameter Real gOuter = 5.0 "Reference speed, in m/s";
  ArrayExtendedBase part(gOuter = gOuter) "Moves at {5, 10} m/s";
  output Real first = part.x[1] "Position of part.x[1], in m";
  output Real second = part.x[2] "Position of part.x[2], in m";
end ArrayExtended;
