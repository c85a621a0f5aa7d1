"""Perception: clearance of the target port from a cable segmentation and camera geometry."""
