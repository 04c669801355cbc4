within EventsAndIndex.Translational;
model Damper "Linear damper with its relative position as a declared state, as in the Modelica Standard Library"
  parameter Real d(unit = "N.s/m", min = 0) = 1 "Damping constant";
  Real s_rel(unit = "m", start = 0) "Relative position, flange_b.s - flange_a.s";
  Real v_rel(unit = "m/s") "Relative velocity";
  Real f(unit = "N") "Force from flange_a to flange_b";
  Flange flange_a "Left flange";
  Flange flange_b "Right flange";
equation
  s_rel = flange_b.s - flange_a.s;
  v_rel = der(s_rel);
  flange_b.f = f;
  flange_a.f = -f;
  f = d*v_rel;
end Damper;
