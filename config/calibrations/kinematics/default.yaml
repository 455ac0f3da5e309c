# Duckietown's kinematics calibration, in the format its calibration writes
# (/data/config/calibrations/kinematics/<robot>.yaml). These are Duckietown's
# defaults; copy the robot's own file over it (or point
# calibration.kinematics at it) so a calibrated robot keeps its numbers.
baseline: 0.1
calibration_time: 2018-09-21-17:39:43
gain: 1.0
k: 27.0
limit: 1.0
radius: 0.0318
trim: 0.0
