within EventsAndIndex.Translational;
model Fixed "Flange fixed in the housing"
  parameter Real s0(unit = "m") = 0 "Position of the flange";
  Flange flange "The fixed flange";
equation
  flange.s = s0;
end Fixed;
