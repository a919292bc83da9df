"""Display names and colours of the controllers (reports, plots, videos)."""

LABELS = {"none": "no control", "servo": "servo (open loop)", "lqr": "LQR", "lqr-pid": "LQR-PID", "lqr-smc": "LQR-SMC",
          "smc-boundary": "SMC boundary layer", "smc-twisting": "SMC super-twisting"}

COLORS = {"servo": "tab:gray", "lqr": "tab:blue", "lqr-pid": "tab:green", "lqr-smc": "tab:red",
          "smc-boundary": "tab:purple", "smc-twisting": "tab:orange"}
