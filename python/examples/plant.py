"""The plant of the examples: the paper's unicycle integrated by RK4 in
numpy, the model a user would bring."""

import math

import numpy as np


def rhs(x, u):
    v = u[0] + u[1]
    return np.array([v * math.cos(x[2]), v * math.sin(x[2]), u[0] - u[1]])


def rk4(x, u, h):
    k1 = rhs(x, u)
    k2 = rhs(x + 0.5 * h * k1, u)
    k3 = rhs(x + 0.5 * h * k2, u)
    k4 = rhs(x + h * k3, u)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def distance(x):
    """‖x‖ with the heading wrapped to [−π, π]."""
    return math.hypot(x[0], x[1], math.remainder(x[2], 2 * math.pi))
