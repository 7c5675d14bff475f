"""Applications: the command line, the demo, plots and reports."""
