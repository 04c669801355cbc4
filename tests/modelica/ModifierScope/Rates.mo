within ModifierScope;
model Rates "Two positions moving at constant rates from 0: x = v t"
  parameter Real g = 1.0 "Reference speed, in m/s; the default the modifiers must not take";
  parameter Real v[2] "Speeds, in m/s; set by the modifiers";
  Real x[2](each start = 0, each fixed = true) "Positions, in m";
equation
  der(x) = v;
end Rates;
