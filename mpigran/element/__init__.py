"""Stress-point (element) tests: imposed homogeneous velocity gradient.

``loading`` gives L(t) and the initial stress of a scene (shared with the SPH
element scenes), ``driver`` integrates one material point with scipy,
``stationary`` finds the stationary simple-shear state (docs/method/scenes.md §3).
"""
