within EventsAndIndex.Translational;
model Mass "Sliding mass with two rigidly connected flanges"
  parameter Real m(unit = "kg", min = 0) = 1 "Mass";
  Real s(unit = "m", start = 0, stateSelect = StateSelect.prefer) "Absolute position of the centre";
  Real v(unit = "m/s", start = 0, stateSelect = StateSelect.prefer) "Absolute velocity";
  Real a(unit = "m/s2") "Absolute acceleration";
  Flange flange_a "Left flange";
  Flange flange_b "Right flange";
equation
  flange_a.s = s;
  flange_b.s = s;
  v = der(s);
  a = der(v);
  m*a = flange_a.f + flange_b.f;
end Mass;
