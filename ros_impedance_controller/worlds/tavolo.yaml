# Locosim's "tavolo": the table under the mounted UR5 (world frame, m).
# The arm hangs from a frame above it; base_link is at (0.5, 0.35, 1.75).
objects:
  - name: floor
    shape: plane
    position: [0.0, 0.0, 0.0]
    rgba: [0.85, 0.85, 0.85, 1.0]
  - name: table_top
    shape: box
    size: [1.0, 0.8, 0.04]
    position: [0.5, 0.4, 0.85]
    rgba: [0.55, 0.38, 0.22, 1.0]
