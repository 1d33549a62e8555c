"""Motion-based hierarchical segmentation (paper §3).

:func:`segment` partitions the vertices of an animated mesh into parts that
each move by one affine transform per frame, with the fewest parts it finds
under an error bound: half-edge-collapse decimation guided by the
motion-compensation cost (eqs. 3–5), then removal of superfluous parts with
refinement (the paper's over-segmentation fix).  Non-normative: the decoder
only ever sees the resulting labels and transforms.
"""
from famc.encoder.segmentation.decimation import Criterion
from famc.encoder.segmentation.api import (DEFAULT_CRITERION, Segmentation, iter_segmentations, segment,
                                           segment_bounds)

__all__ = ["Criterion", "DEFAULT_CRITERION", "Segmentation", "iter_segmentations", "segment", "segment_bounds"]
