"""Aiding measurement models: GNSS (loose and tight), vehicle constraints, AHRS."""
