"""Thin bridge between Blender data and the numpy arrays that ``core`` works on."""
