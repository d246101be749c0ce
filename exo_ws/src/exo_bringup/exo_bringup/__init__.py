"""exo_bringup: start the whole node graph (``bringup``) and the simulated walk (``demo``)."""
