# A floor plan for `teachrl evaluate --task navigation --rooms examples/rooms/lab.yaml`:
# ir-sim's own world YAML (walls as linestring obstacles, furniture as polygon obstacles, the
# robot's state as the start) with the exits marked. See docs/navigation.md.
world:
  height: 12
  width: 14
  step_time: 0.1
robot:
  - kinematics: {name: diff}
    shape: {name: circle, radius: 0.12}
    state: [2.0, 2.0, 0.0]
obstacle:
  # the outer walls, with a door in the right wall between y = 3.0 and y = 4.0
  - shape: {name: linestring, vertices: [[6.0, 4.0], [6.0, 7.0], [0.0, 7.0], [0.0, 0.0], [6.0, 0.0], [6.0, 3.0]]}
  # a desk and a cupboard
  - shape: {name: polygon, vertices: [[1.0, 4.5], [2.5, 4.5], [2.5, 5.3], [1.0, 5.3]]}
  - shape: {name: polygon, vertices: [[4.0, 6.2], [5.5, 6.2], [5.5, 6.8], [4.0, 6.8]]}
exits:
  - [[6.0, 3.0], [6.0, 4.0]]
