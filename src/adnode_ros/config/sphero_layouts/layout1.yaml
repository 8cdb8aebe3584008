# Table 4, Layout 1 (the robot starts on the table): paper sheets around the centre, so a run
# from either short end to the centre crosses from the table onto paper.
name: layout1
table: {x: [-1.27, 1.27], y: [-0.635, 0.635]}
background: table
patches:
  - {texture: paper, x: [-0.42, 0.18], y: [-0.30, 0.30]}
  - {texture: paper, x: [0.18, 0.60], y: [-0.05, 0.55]}
