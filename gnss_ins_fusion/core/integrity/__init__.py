"""Integrity: statistical tests, exclusion, protection levels and the monitor."""
