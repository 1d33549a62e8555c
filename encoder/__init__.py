"""famc.encoder — the non-normative encoder: inputs, segmentation, fitting, rate control."""
