"""Display names and colours of the controllers (reports, plots, videos)."""

LABELS = {"none": "no control", "servo": "servo (open loop)", "lqr": "LQR", "lqr-pid": "LQR-PID", "lqr-smc": "LQR-SMC",
          "smc-boundary": "SMC boundary layer", "smc-twisting": "SMC super-twisting"}

COLORS = {"servo": "tab:gray", "lqr": "tab:blue", "lqr-pid": "tab:green", "lqr-smc": "tab:red",
          "smc-boundary": "tab:purple", "smc-twisting": "tab:orange"}

#: Line styles where lines lie on one another (the three sliding-mode laws move
#: the crane alike): dashes and dots let the one underneath show. Solid if absent.
LINESTYLES = {"smc-boundary": "--", "smc-twisting": ":"}
#: Hollow markers, a tenth of a line apart, for the same laws where a dash
#: pattern already means something (compare's x solid, y dashed).
MARKERS = {"smc-boundary": "o", "smc-twisting": "^"}
