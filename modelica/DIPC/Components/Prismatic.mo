within DIPC.Components;
model Prismatic "Frictionless prismatic joint along the x axis of frame_a, without drive"
  Frame frame_a "Frame the rail is fixed to";
  Frame frame_b "Frame of the sliding body";
  Real s(unit = "m", start = 0, stateSelect = StateSelect.prefer) "Position of frame_b along the rail";
  Real v(unit = "m/s", start = 0, stateSelect = StateSelect.prefer) "Velocity of frame_b along the rail";
equation
  frame_b.x = frame_a.x + s*cos(frame_a.phi);
  frame_b.z = frame_a.z + s*sin(frame_a.phi);
  frame_b.phi = frame_a.phi;
  v = der(s);
  // massless: forces and torques balance; no force along the rail
  frame_a.fx + frame_b.fx = 0;
  frame_a.fz + frame_b.fz = 0;
  frame_a.tau + frame_b.tau + s*(cos(frame_a.phi)*frame_b.fz - sin(frame_a.phi)*frame_b.fx) = 0;
  cos(frame_a.phi)*frame_b.fx + sin(frame_a.phi)*frame_b.fz = 0;
end Prismatic;
