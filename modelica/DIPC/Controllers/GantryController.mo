within DIPC.Controllers;
block GantryController "Cart to set-point with little residual sway, LQR on the hanging equilibrium (gains from cosim.controllers.native, design gantry)"
  extends StateFeedback;
end GantryController;
