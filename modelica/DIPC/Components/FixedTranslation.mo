within DIPC.Components;
model FixedTranslation "Massless rigid link from frame_a to frame_b"
  parameter Real rx(unit = "m") = 0 "Offset of frame_b along the x axis of frame_a";
  parameter Real rz(unit = "m") = 1 "Offset of frame_b along the z axis of frame_a";
  Frame frame_a "Start of the link";
  Frame frame_b "End of the link";
protected
  Real dx(unit = "m") "Horizontal offset of frame_b from frame_a";
  Real dz(unit = "m") "Vertical offset of frame_b from frame_a";
equation
  dx = rx*cos(frame_a.phi) - rz*sin(frame_a.phi);
  dz = rx*sin(frame_a.phi) + rz*cos(frame_a.phi);
  frame_b.x = frame_a.x + dx;
  frame_b.z = frame_a.z + dz;
  frame_b.phi = frame_a.phi;
  frame_a.fx + frame_b.fx = 0;
  frame_a.fz + frame_b.fz = 0;
  frame_a.tau + frame_b.tau + dx*frame_b.fz - dz*frame_b.fx = 0;
end FixedTranslation;
