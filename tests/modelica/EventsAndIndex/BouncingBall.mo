within EventsAndIndex;
model BouncingBall "Ball dropped from a height, bouncing with a coefficient of restitution (when, reinit, pre)"
  parameter Real h0(unit = "m") = 1 "Initial height";
  parameter Real e(unit = "1") = 0.8 "Coefficient of restitution";
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration";
  output Real h(unit = "m", start = 1, fixed = true) "Height above the floor";
  output Real v(unit = "m/s", start = 0, fixed = true) "Vertical velocity, up";
equation
  der(h) = v;
  der(v) = -g;
  when h <= 0 then
    reinit(v, -e*pre(v));
  end when;
  annotation(experiment(StartTime = 0, StopTime = 3, Tolerance = 1e-10, Interval = 0.01));
end BouncingBall;
