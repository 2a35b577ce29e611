"""PyBullet simulation: World, grasp execution and validation, demos (see docs/simulation.md)."""
