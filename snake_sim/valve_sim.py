"""The steppable valve-driven simulation, by the name the ROS simulation node imports."""

from snake_sim.snake import ValveSnake as ValveSimulation

__all__ = ["ValveSimulation"]
