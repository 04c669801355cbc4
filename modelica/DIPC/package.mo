within ;
package DIPC "Cart carrying a double pendulum: inverted (DIPC) and gantry-crane configurations"
  annotation(Documentation(info = "<html>
<p>A cart of mass m1 moves on a horizontal rail. Link 1 (massless, length l1) is hinged on the
cart and carries the point mass m2; link 2 (massless, length l2) is hinged at m2 and carries the
point mass m3. The generalised coordinates are the cart position x, the angle theta1 of link 1
from the vertical and the angle theta2 of link 2 relative to link 1.</p>
<p>The equations of motion are d'Alembert's principle written from the kinematics of the three
masses; they are independent of the matrix form in the user's hand derivation, which the suite
audits against them.</p>
</html>"));
end DIPC;
