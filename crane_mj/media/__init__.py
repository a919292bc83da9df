"""What a run looks like: static plots, rerun recordings, offscreen videos."""
