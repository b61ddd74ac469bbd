"""Writers of lbmsk's results, one module per kind of result (inverse dynamics, static optimisation,
inverse kinematics, simulation, tracking, NMPC, strength, dynamometer, URDF) and the provenance
header they share. Computations return result objects; only this package (and the file formats in
:mod:`lbmsk.io` it uses) writes files. Nothing below this layer imports it."""
