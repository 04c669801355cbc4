within PackagingLib;
package Units "SI types"
  type Length = Real(final quantity = "Length", final unit = "m", displayUnit = "mm");
  type Velocity = Real(final quantity = "Velocity", final unit = "m/s");
  type Acceleration = Real(final quantity = "Acceleration", final unit = "m/s2");
  type Mass = Real(final quantity = "Mass", final unit = "kg", min = 0);
  type Force = Real(final quantity = "Force", final unit = "N");
end Units;
