"""What travels between processes: tracked-object messages (odometry, pose, Autoware) and the predictions document."""
