"""Math tools, plotting and rviz markers."""
