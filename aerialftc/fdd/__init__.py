"""Fault detection and diagnosis: the perfect FDD and the neural-network FDD (Ch 3.2.3)."""

KINDS = ("feedforward", "cascade")  # network types (Figs 3.6, 3.7)
STRUCTURES = ("two_net", "one_net", "bank")  # FDD structures (Figs 3.3, 3.4, 3.5)
