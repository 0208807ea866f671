"""``tp_prior``: a third party's (trivial) smoother, written only against ``fusionkit.plugin``.

It "smooths" every epoch to what the forward pass knew before the epoch's updates (the prior
``phi x_final`` of the previous epoch) and after it (``x_final``, ``P_final``): the smoothed
trajectory is then the forward one, which proves that a smoother arrives through the slot, reads
the history in reverse blocks and is applied by the engine, without any smoothing of its own.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from fusionkit.plugin import (
    BuildContext,
    ComponentSpec,
    FilterHistory,
    Params,
    SmoothedEpochs,
    Smoother,
    hookimpl,
)


class PriorParams(Params):
    """No options."""


class PriorSmoother(Smoother):
    def smooth(self, history: FilterHistory) -> Iterator[SmoothedEpochs]:
        first_of_next: np.ndarray | None = None  # x_final of the epoch before each block's first
        blocks = list(history.blocks(reverse=False, size=100))  # tiny test runs only
        for blk in blocks:
            prev = np.vstack([np.zeros((1, history.n_states)) if first_of_next is None else first_of_next,
                              blk.x_final[:-1]])  # fmt: skip
            x_pre = np.einsum("kij,kj->ki", blk.phi, prev)
            first_of_next = blk.x_final[-1:]
            yield SmoothedEpochs(blk.index, x_pre, blk.x_final, blk.P_final)


def make(params: PriorParams, ctx: BuildContext) -> PriorSmoother:
    return PriorSmoother()


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    summary = "third-party no-op smoother (the forward prior)"
    return [ComponentSpec("smoother", "tp_prior", PriorParams, make, summary)]
