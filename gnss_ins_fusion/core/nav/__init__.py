"""Navigation models: Earth, attitude, frames, units, the strapdown, the nominal state."""
