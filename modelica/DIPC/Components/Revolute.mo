within DIPC.Components;
model Revolute "Frictionless revolute joint without drive"
  parameter Real n(unit = "1") = 1 "Sense of the joint angle: +1 counterclockwise, -1 clockwise";
  Frame frame_a "Frame of the carrying body";
  Frame frame_b "Frame of the carried body";
  Real phi(unit = "rad", start = 0, stateSelect = StateSelect.prefer) "Joint angle, frame_b relative to frame_a in the sense n";
  Real w(unit = "rad/s", start = 0, stateSelect = StateSelect.prefer) "Joint angular velocity";
equation
  frame_b.x = frame_a.x;
  frame_b.z = frame_a.z;
  frame_b.phi = frame_a.phi + n*phi;
  w = der(phi);
  frame_a.fx + frame_b.fx = 0;
  frame_a.fz + frame_b.fz = 0;
  frame_a.tau = 0;
  frame_b.tau = 0;
end Revolute;
