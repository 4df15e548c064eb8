"""Exchanging legs a and b in a tracking result: the other answer to "which leg is which" at a crossing."""

from __future__ import annotations

import numpy as np

from .figure import N_NODES, N_STICKS

NODE_SWAP = np.array([0, 1, 2, 3, 4, 5, 6, 8, 7, 10, 9])
ANGLE_SWAP = np.array([0, 1, 2, 3, 4, 5, 7, 6, 9, 8])
CLINICAL_SWAP = np.array([2, 3, 0, 1, 4])


def swap_result_legs(result) -> None:
    """Exchange legs a and b in a FrameResult, in place."""
    result.nodes = result.nodes[NODE_SWAP]
    result.alpha = result.alpha[ANGLE_SWAP]
    result.clinical = result.clinical[CLINICAL_SWAP]
    result.stick_energy = result.stick_energy[ANGLE_SWAP]
    if result.predicted is not None:
        result.predicted = result.predicted[NODE_SWAP]
    if result.alpha_predicted is not None:
        result.alpha_predicted = result.alpha_predicted[ANGLE_SWAP]
    if result.areas is not None:
        result.areas = [result.areas[i] for i in NODE_SWAP]
    if getattr(result, "radii", None) is not None:
        result.radii = result.radii[NODE_SWAP]
    if result.tables is not None:
        result.tables = [result.tables[i] for i in NODE_SWAP]
    result.flags = {_swap_name(k): v for k, v in result.flags.items()}


def _swap_name(name: str) -> str:
    if "leg_a" in name or name.endswith("_a"):
        return name.replace("_a", "_b")
    if "leg_b" in name or name.endswith("_b"):
        return name.replace("_b", "_a")
    return name


assert NODE_SWAP.size == N_NODES and ANGLE_SWAP.size == N_STICKS
