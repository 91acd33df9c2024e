"""Layer 3: the equations as CasADi Functions: the Backward-Euler residual of eq. (8) with its
AD Jacobian, the Baumgarte-stabilised KKT system of eq. (15) with RK4, and the static balance.

Imports model, trajectories, elements and _core.
"""
