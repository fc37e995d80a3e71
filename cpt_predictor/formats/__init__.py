"""What travels between processes: tracked-object message conventions and the predictions document (no ROS)."""
