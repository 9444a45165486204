"""Simulated affordance episodes: PyBullet scene, random actions, MCAP episode logs."""
