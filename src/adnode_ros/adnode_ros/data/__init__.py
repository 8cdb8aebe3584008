"""Data: collection policies, rosbag2 MCAP bag read/write, trajectories and training windows."""
