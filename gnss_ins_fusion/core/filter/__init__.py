"""The error-state filter: error model, EKF update, gating, the measurement interface."""
