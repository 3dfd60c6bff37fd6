"""Robots: URDF generation and secure parsing, the Pinocchio backend, and aiming any pan-tilt chain."""
