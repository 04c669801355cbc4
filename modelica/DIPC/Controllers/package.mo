within DIPC;
package Controllers "State-feedback controllers of the cart double pendulum, compiled to native FMUs"
  annotation(Documentation(info = "<html>
<p>Each controller measures the plant state x, theta1, theta2, v, omega1, omega2 and the cart
set-point x_ref, and commands the cart force F = -K (s - s_ref), s_ref being the cart at x_ref
and everything else zero. The gains K are parameters: they are designed in Python
(cosim.controllers.native) for the plant parameters of each scenario and set before
initialisation, exactly as the Python controllers of cosim.controllers design them inside
their FMUs.</p>
</html>"));
end Controllers;
