"""Offline swing optimisation (paper Sec. III)."""
