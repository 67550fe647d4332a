"""Promptable segmenters: one protocol, several backends."""
