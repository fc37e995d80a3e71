"""The predictor core shared by the node and the offline tools: frames in, pairs and predictions out (no ROS)."""
