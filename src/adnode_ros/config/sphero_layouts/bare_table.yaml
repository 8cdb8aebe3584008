# The bare pool table (no paper): the data-collection layout for the "table" texture.
# Table: the playing surface of a 9-ft pool table, 2.54 m x 1.27 m, centred on odom's origin.
# Textures' friction coefficients are the assigned values of robots/sphero.py (table 0.5,
# paper 0.2): labels for Phase 1, not measurements. On hardware, measure the table's corners
# in odom (the frame `adnode calibrate` sets up) and hand-label the paper sheets the same way.
name: bare_table
table: {x: [-1.27, 1.27], y: [-0.635, 0.635]}
background: table
patches: []
