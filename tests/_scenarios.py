"""Test helper: a small scenario (60 samples, 8 support points) that solves in a second,
with the paper's method pinned (breaking-criterion descent, C1 join), whose behaviour the
CLI tests were written against."""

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
join = "c1"
[optimizer]
method = "paper"
e_prime_limit = 0.05
max_iterations = 15
"""
