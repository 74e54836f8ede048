"""Spherical harmonics: the real basis, its recurrence, rotation, convolution and quadrature. No bpy use."""
