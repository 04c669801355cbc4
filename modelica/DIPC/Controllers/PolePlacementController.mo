within DIPC.Controllers;
block PolePlacementController "Pole placement about the upright equilibrium (gains from cosim.controllers.native, design pole_placement)"
  extends StateFeedback;
end PolePlacementController;
