# The table covered with paper: the data-collection layout for the "paper" texture.
name: all_paper
table: {x: [-1.27, 1.27], y: [-0.635, 0.635]}
background: table
patches:
  - {texture: paper, x: [-1.27, 1.27], y: [-0.635, 0.635]}
