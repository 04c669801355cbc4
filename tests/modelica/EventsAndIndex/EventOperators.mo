within EventsAndIndex;
model EventOperators "initial(), change() and terminal() on a sine that a hysteresis turns into a square wave"
  parameter Real threshold(unit = "1") = 0.5 "Hysteresis half-width";
  output Real x(unit = "1", start = 0, fixed = true) "sin(time)";
  discrete Real high(start = 0) "1 after x rose above threshold, 0 after it fell below -threshold";
  discrete Real changes(start = 0) "Number of changes of high";
  discrete Real started(start = 0) "Set to 1 by the initial event";
  discrete Real finished(start = 0) "Set to 1 by the terminal event";
equation
  der(x) = cos(time);
  when x > threshold then
    high = 1;
  elsewhen x < -threshold then
    high = 0;
  end when;
  when change(high) then
    changes = pre(changes) + 1;
  end when;
  when initial() then
    started = 1;
  end when;
  when terminal() then
    finished = 1;
  end when;
  annotation(experiment(StartTime = 0, StopTime = 10, Tolerance = 1e-10, Interval = 0.01));
end EventOperators;
