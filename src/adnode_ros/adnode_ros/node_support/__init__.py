"""What the rclpy nodes share (one module per executable lives in ``adnode_ros.nodes``): the
rclpy side of the message layer, parameters from settings dataclasses, the run / timer /
diagnostics idiom, QoS for bags, the orderly stop, the lock-step start gate, finding shipped
models. Imports rclpy; the core below never imports it."""
