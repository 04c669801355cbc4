within EventsAndIndex;
model HysteresisController "A heater switched by a thermostat with hysteresis (when, elsewhen, pre, edge)"
  parameter Real tau(unit = "s") = 2 "Time constant of the room";
  parameter Real T_ambient(unit = "degC") = 7 "Ambient temperature";
  parameter Real T_heated(unit = "degC") = 27 "Temperature the heater would reach";
  parameter Real T_low(unit = "degC") = 15 "Switch-on threshold";
  parameter Real T_high(unit = "degC") = 19 "Switch-off threshold";
  output Real T(unit = "degC", start = 12, fixed = true) "Room temperature";
  discrete Real heating(start = 1) "1 while the heater is on, 0 while off";
  discrete Real switchOns(start = 0) "Number of times the heater was switched on";
equation
  tau*der(T) = (if heating > 0.5 then T_heated else T_ambient) - T;
  when T > T_high then
    heating = 0;
  elsewhen T < T_low then
    heating = 1;
  end when;
  when edge(heating > 0.5) then
    switchOns = pre(switchOns) + 1;
  end when;
  annotation(experiment(StartTime = 0, StopTime = 20, Tolerance = 1e-10, Interval = 0.01));
end HysteresisController;
