package ModifierScope "Modifiers whose right-hand side names a parameter of the enclosing model (MLS 7.2.4)"
  model Falling "A body speeding up at g from rest: v = g t"
    parameter Real g = 1.0 "Acceleration, in m/s2; the default the modifiers must override";
    Real v(start = 0, fixed = true) "Speed, in m/s";
  equation
    der(v) = g;
  end Falling;

  model Middle "One level down: passes its own g on"
    parameter Real g = 2.0 "Acceleration, in m/s2";
    Falling body(g = g) "Falls at this model's g";
  end Middle;

  model OneLevel "body.g = g is the enclosing g = 3, not body.g itself"
    parameter Real g = 3.0 "Acceleration, in m/s2";
    Falling body(g = g) "Falls at 3 m/s2";
    Falling doubled(g = 2*g) "Falls at 6 m/s2";
    output Real v = body.v "Speed of body, in m/s";
    output Real vDoubled = doubled.v "Speed of doubled, in m/s";
  end OneLevel;

  model TwoLevel "middle.g = g = 3, then middle.body.g = middle.g = 3"
    parameter Real g = 3.0 "Acceleration, in m/s2";
    Middle middle(g = g) "Passes 3 m/s2 on";
    output Real v = middle.body.v "Speed of the innermost body, in m/s";
  end TwoLevel;

  model Extended "extends Falling(g = gOuter): the modifier is taken in this class"
    parameter Real gOuter = 3.0 "Acceleration, in m/s2";
    extends Falling(g = gOuter);
    output Real speed = v "Speed, in m/s";
  end Extended;
end ModifierScope;
