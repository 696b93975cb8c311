"""Test helper: a small scenario (60 samples, 8 support points) that solves in a second."""

SMALL = """
name = "small"
safety_margin = 0.02
[path]
samples = 60
[[obstacles]]
center = [0.65, 0.0, 0.45]
radius = 0.06
[deformation]
n_support = 8
[optimizer]
e_prime_limit = 0.05
max_iterations = 15
"""
