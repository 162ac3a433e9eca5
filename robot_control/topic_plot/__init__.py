"""The core of ``plot_topics`` (``robot_control/scripts/plot_topics``), without rospy.

* ``core``: rqt_plot's field syntax, numbers out of ROS messages, the recorded series, CSV;
* ``figure``: the matplotlib figure of a recording.
"""
