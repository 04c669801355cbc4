within DIPC;
package Components "Planar mechanics in the x-z plane, and the two DIPC configurations assembled from it with connect()"
  annotation(Documentation(info = "<html>
<p>Frames carry the position (x horizontal, z vertical, m) and the orientation phi (rad,
counterclockwise from x towards z) of a point of a body, and the cut forces fx, fz (N) and
torque tau (N.m, counterclockwise) into the component (flow variables). Components: World,
Prismatic (rail), Revolute (joint), FixedTranslation (massless link), PointMass, WorldForce and
Torque (sources). InvertedDoublePendulum and GantryDoublePendulum have the variables,
parameters, inputs and outputs of DIPC.InvertedDoublePendulum and DIPC.GantryDoublePendulum.</p>
</html>"));
end Components;
