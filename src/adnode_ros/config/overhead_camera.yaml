# Calibration of the simulated overhead camera (DiffDriveSim, 640x480, fovy 52 deg) in the ROS
# camera_calibration format (what `cameracalibrator` writes and camera_info_manager reads).
# camera_driver publishes it as /camera/camera_info; replace it with your camera's file.
# Pixel centres sit at integer coordinates, so cx = (width - 1) / 2, cy = (height - 1) / 2.
image_width: 640
image_height: 480
camera_name: overhead_sim
camera_matrix:
  rows: 3
  cols: 3
  data: [492.0729219790311, 0.0, 319.5, 0.0, 492.0729219790311, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [492.0729219790311, 0.0, 319.5, 0.0, 0.0, 492.0729219790311, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
