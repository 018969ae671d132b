"""recede: nonlinear model predictive control for nonholonomic systems.

The paper's unicycle and car-like vehicle (Fontes' continuous-time MPC
with a sampling feedback), their optimal-control problems solved by Ipopt,
an SQP (Clarabel or a Riccati interior point) or an augmented-Lagrangian
L-BFGS, the controller's step for a plant of your own, the simulated closed
loop, and Theorem 1's conditions checked for a design.

>>> import recede
>>> ocp = recede.Ocp("unicycle", intervals=20)
>>> sol = ocp.solve([1.0, 1.0, 0.0], solver="sqp")
>>> sol["success"], sol["states"].shape
(True, (21, 3))

Bad arguments raise ``ValueError`` naming the argument and its value; a
solve or a loop that cannot go on raises ``recede.SolveError`` (a
``RuntimeError``). Solves and loops release the GIL.
"""

from ._recede import Controller, Ocp, SolveError, check, simulate, solver_names

__all__ = ["Controller", "Ocp", "SolveError", "check", "simulate", "solver_names"]
