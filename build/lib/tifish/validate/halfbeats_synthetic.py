"""`tifish validate halfbeats-synthetic`: planted half-beats, c and GLM exponent recovered."""
from tifish.analysis.validation import run  # noqa: F401 - the case lives with the analysis
