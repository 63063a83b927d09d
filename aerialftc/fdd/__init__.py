"""Fault detection and diagnosis: the perfect FDD and the neural-network FDD (Ch 3.2.3)."""

KINDS = ("feedforward", "cascade")  # network types (Figs 3.6, 3.7)
STRUCTURES = ("two_net", "one_net", "bank")  # FDD structures (Figs 3.3, 3.4, 3.5)

TRAIN_INSTALL = "pip install 'aerialftc[train]'"  # torch: training only (flying is numpy)


def require_torch(what: str) -> None:
    """Raise ImportError saying what to install when PyTorch (the ``train`` extra) is missing."""
    try:
        import torch  # noqa: F401
    except ImportError:
        raise ImportError(f"{what} trains networks and needs PyTorch: {TRAIN_INSTALL}") from None
