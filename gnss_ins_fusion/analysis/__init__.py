"""Analysis on top of the core (numpy/scipy): evaluation against truth, Allan variance."""
