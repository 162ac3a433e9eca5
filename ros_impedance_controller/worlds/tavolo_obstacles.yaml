# Locosim's "tavolo_obstacles": the table plus the two obstacles of lab 8,
# section 3, resting on the table top (z = 0.87 m). World frame, m.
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
  - name: cube
    shape: box
    size: [0.25, 0.25, 0.25]
    position: [0.125, 0.75, 0.975]
    rgba: [0.1, 0.1, 0.1, 1.0]
    obstacle: true
  - name: cylinder
    shape: cylinder
    radius: 0.125
    height: 0.3
    position: [0.6, 0.25, 1.0]
    rgba: [0.1, 0.1, 0.1, 1.0]
    obstacle: true
