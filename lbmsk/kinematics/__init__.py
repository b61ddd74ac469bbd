"""From marker trajectories to joint angles: marker maps, marker kinematics of the model, the bounded
Gauss-Newton solve, static calibration and inverse kinematics."""
