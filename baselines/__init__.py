"""The paper's baselines: the heuristic trajectory, SCA (Algorithm 1), T/NPB, an upper bound on
R-bar, one comparison path for every method, and the reproduction of Figs. 2 and 3.

Modules are imported on demand (``cvxpy`` is heavy): ``from baselines import sca``.
"""
