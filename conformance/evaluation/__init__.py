"""Evaluation: rate-distortion against peers, pictures, viewing (famc-eval)."""
