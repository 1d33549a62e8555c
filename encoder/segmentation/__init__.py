"""Motion-based hierarchical segmentation (paper §3)."""
