"""Pure numpy/scipy navigation core: no ROS imports here (see the package docstring)."""
