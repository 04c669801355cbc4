within DIPC.Controllers;
block LqrController "LQR about the upright equilibrium (gains from cosim.controllers.native, design lqr)"
  extends StateFeedback;
end LqrController;
