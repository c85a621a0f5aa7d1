"""Segmentation models shipped with bt-cable (fitted calibration files, YAML)."""
