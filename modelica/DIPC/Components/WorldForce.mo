within DIPC.Components;
model WorldForce "Force given in world coordinates, acting on the body at frame"
  Frame frame "Frame the force acts on";
  Real fx(unit = "N") "Horizontal force on the body";
  Real fz(unit = "N") "Vertical force on the body";
equation
  frame.fx = -fx;
  frame.fz = -fz;
  frame.tau = 0;
end WorldForce;
