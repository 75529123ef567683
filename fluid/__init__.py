"""Taichi SPH solver for the batter (no import of sim/, server/ or pybullet)."""
