"""Readers of the formats episodes come in, and the detection of which one a path is."""
