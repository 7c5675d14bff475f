"""Initialisation: levelling, gyrocompassing, course alignment, stationary detection."""
