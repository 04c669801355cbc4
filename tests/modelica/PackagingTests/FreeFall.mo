within PackagingTests;
model FreeFall "A body dropped from rest under the library's standard gravity: h = h0 - g_n t^2/2"
  import PackagingLib.g_n;
  import SI = PackagingLib.Units;
  import PackagingLib.Units.*;
  parameter SI.Mass m = 2 "Mass of the body";
  output SI.Length h(start = 10, fixed = true) "Height";
  output SI.Velocity v(start = 0, fixed = true) "Vertical velocity, upwards";
  output SI.Acceleration a "Acceleration";
  output Force weight "Weight of the body";
equation
  der(h) = v;
  der(v) = a;
  a = -g_n;
  weight = m*PackagingLib.g_n;
  annotation(experiment(StopTime = 1, Tolerance = 1e-10));
end FreeFall;
