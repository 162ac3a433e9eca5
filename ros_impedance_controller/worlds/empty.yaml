# Nothing around the robot but a floor at z = 0 (world frame, m).
objects:
  - name: floor
    shape: plane
    position: [0.0, 0.0, 0.0]
    rgba: [0.85, 0.85, 0.85, 1.0]
