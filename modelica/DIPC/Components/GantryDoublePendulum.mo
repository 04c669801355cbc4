within DIPC.Components;
model GantryDoublePendulum "Double-pendulum gantry crane from components: links hang from the cart, measured from the downward vertical"
  extends CartDoublePendulum(final up = -1);
end GantryDoublePendulum;
