"""Readers of input animations (OBJ, OBJ sequences, PC2, MDD)."""
