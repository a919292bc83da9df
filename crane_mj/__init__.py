"""crane-mj: a MuJoCo gantry crane for designing and proving anti-sway control."""
