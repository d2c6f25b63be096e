"""The rod's quasi-static equilibrium: the free nodes settle where the energy is least."""

from scipy.optimize import minimize


def relax(state, model, free):
    """
    Let the ``free`` nodes settle: minimise the rod's energy with the others fixed.

    Parameters
    ----------
    state : numpy.ndarray, shape (N, 2)
        The shape to start from (the warm start).
    model : RodModel
        The rod.
    free : numpy.ndarray of int
        The nodes that move.

    Returns
    -------
    numpy.ndarray, shape (N, 2)

    """
    def objective(x):
        shape = state.copy()
        shape[free] = x.reshape(-1, 2)
        energy, grad = model.energy(shape)
        return energy, grad[free].ravel()

    result = minimize(objective, state[free].ravel(), jac=True, method='L-BFGS-B')
    shape = state.copy()
    shape[free] = result.x.reshape(-1, 2)
    return shape
