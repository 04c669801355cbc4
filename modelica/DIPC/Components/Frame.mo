within DIPC.Components;
connector Frame "Planar frame: position and orientation of a point of a body, and the cut force and torque into the component"
  Real x(unit = "m") "Horizontal position";
  Real z(unit = "m") "Vertical position";
  Real phi(unit = "rad") "Orientation, counterclockwise from x towards z";
  flow Real fx(unit = "N") "Horizontal cut force into the component";
  flow Real fz(unit = "N") "Vertical cut force into the component";
  flow Real tau(unit = "N.m") "Cut torque into the component, counterclockwise";
end Frame;
