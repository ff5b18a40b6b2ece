"""Test-wide settings, applied before mujoco or jax are imported."""

import os

# Headless rendering; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
