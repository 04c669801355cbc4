within EventsAndIndex.Translational;
connector Flange "Translational flange: absolute position and the cut force into the component"
  Real s(unit = "m") "Absolute position of the flange";
  flow Real f(unit = "N") "Cut force, positive into the component";
end Flange;
