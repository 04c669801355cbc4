within EventsAndIndex.Translational;
model Spring "Linear massless spring"
  parameter Real c(unit = "N/m", min = 0) = 1 "Stiffness";
  parameter Real s_rel0(unit = "m") = 0 "Unstretched length";
  Real s_rel(unit = "m") "Elongation, flange_b.s - flange_a.s";
  Real f(unit = "N") "Force from flange_a to flange_b";
  Flange flange_a "Left flange";
  Flange flange_b "Right flange";
equation
  s_rel = flange_b.s - flange_a.s;
  flange_b.f = f;
  flange_a.f = -f;
  f = c*(s_rel - s_rel0);
end Spring;
