"""Control of cable robots with sagging cables: the top layer (it imports ``certify``, ``solvers``
and the engine; nothing of the library imports it).

* ``kinematics``: the instantaneous inverse kinematic model ``l' = D_a tau_e`` of Dallej et al.
  (eqs 8-34, parabolic cables), in floats from measured quantities and as an interval enclosure
  over a pose box; the float parabolic statics it linearizes.
* ``poses``: rotations, the pose error ``(t, theta u)`` and its interaction matrix (eq 35).
* ``plant``: the simulated robot, elastic catenary cables, its quasi-static forward problem.
* ``servo``: the 3D pose visual servoing loop (eqs 36-37) with the paper's measurement noise,
  Table III statistics, the certified tension feasibility along the trajectory.

See docs/control.md.
"""
