# Joint PID gains of the UR5's torque-mode loop (Locosim's values):
# p in N m/rad, i in N m/(rad s), d in N m s/rad. Loaded under the node's
# private namespace (~gains); /set_pids changes them at run time.
gains:
  shoulder_pan_joint: {p: 300.0, i: 0.0, d: 20.0}
  shoulder_lift_joint: {p: 300.0, i: 0.0, d: 20.0}
  elbow_joint: {p: 300.0, i: 0.0, d: 20.0}
  wrist_1_joint: {p: 30.0, i: 0.0, d: 5.0}
  wrist_2_joint: {p: 30.0, i: 0.0, d: 5.0}
  wrist_3_joint: {p: 1.0, i: 0.0, d: 0.5}
