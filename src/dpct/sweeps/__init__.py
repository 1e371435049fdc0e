"""Design sweeps: the sweep file and the run over its points."""
