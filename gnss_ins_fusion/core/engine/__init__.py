"""The INS engine: propagation, timeline, update, health and start-up."""
