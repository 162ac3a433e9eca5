"""Controller components, free of rospy: admittance, IK, obstacle avoidance, payload estimation, polynomials."""
