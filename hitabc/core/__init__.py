"""The base of every phase: diagnostics and the one exception root, their codes and
rendering, atomic file output, the primitive catalogue and the closed vocabularies."""
