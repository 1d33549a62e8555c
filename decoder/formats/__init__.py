"""Writers of decoded animations (PC2, MDD, OBJ, OBJ sequences)."""
