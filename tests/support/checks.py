"""Checks the model tests share."""

import numpy as np


def assert_jacobian_matches_central_differences(model, x, actuators, planes, h=1e-7, rtol=1e-5, atol=1e-8):
    """`model`'s analytic Jacobian at `x` against central differences of its distances, column by column."""
    J = model.jacobian(x, model.state(x, actuators, planes), planes)
    for i in range(model.layout.size):
        dx = np.zeros_like(x)
        dx[i] = h
        fd = (model.distances(x + dx, actuators, planes) - model.distances(x - dx, actuators, planes)) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, rtol=rtol, atol=atol, err_msg=model.layout.names[i])
