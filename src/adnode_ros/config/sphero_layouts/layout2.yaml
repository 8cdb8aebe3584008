# Table 4, Layout 2 (the robot starts on paper): paper sheets at both short ends, the centre
# bare, so a run to the centre crosses from paper onto the table.
name: layout2
table: {x: [-1.27, 1.27], y: [-0.635, 0.635]}
background: table
patches:
  - {texture: paper, x: [-1.27, -0.55], y: [-0.635, 0.635]}
  - {texture: paper, x: [0.55, 1.27], y: [-0.635, 0.635]}
  - {texture: paper, x: [-0.25, 0.15], y: [0.30, 0.635]}
