within EventsAndIndex;
model TranslationalOscillator "Wall - spring - mass 1 - (spring parallel to damper) - mass 2, from connectors"
  import EventsAndIndex.Translational;
  Translational.Fixed wall "The wall";
  Translational.Spring wallSpring(c = 3, s_rel0 = 1) "Spring from the wall to mass 1";
  Translational.Mass mass1(m = 1, s(start = 1.5)) "First mass";
  Translational.Spring couplingSpring(c = 2, s_rel0 = 1) "Spring between the masses";
  Translational.Damper damper(d = 0.5) "Damper between the masses";
  Translational.Mass mass2(m = 2, s(start = 2), v(start = 0.3)) "Second mass";
  output Real x1(unit = "m") "Position of mass 1";
  output Real x2(unit = "m") "Position of mass 2";
equation
  connect(wall.flange, wallSpring.flange_a);
  connect(wallSpring.flange_b, mass1.flange_a);
  connect(mass1.flange_b, couplingSpring.flange_a);
  connect(mass1.flange_b, damper.flange_a);
  connect(couplingSpring.flange_b, mass2.flange_a);
  connect(damper.flange_b, mass2.flange_a);
  x1 = mass1.s;
  x2 = mass2.s;
  annotation(experiment(StartTime = 0, StopTime = 10, Tolerance = 1e-10, Interval = 0.01));
end TranslationalOscillator;
