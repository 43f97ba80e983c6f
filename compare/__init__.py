"""Reads Frames: metrics, the command line, reports."""
