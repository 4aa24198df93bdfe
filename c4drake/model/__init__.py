"""The model layer: pure maths of the cable robot (geometry, rigid body, wrench, cables, catenary,
ropes, lumped mass, kinematics, sensing, feasibility, allocation, trajectories, sagging statics)
and the tension methods (`c4drake.model.tensions`). Imports only the ground modules."""
