within DIPC.Components;
model InvertedDoublePendulum "Double inverted pendulum on a cart from components: links measured from the upward vertical"
  extends CartDoublePendulum(final up = 1);
end InvertedDoublePendulum;
