# All pair predictions of one prediction cycle (one frame of the input).
#
# header.stamp: the frame's stamp (ROS time; the pairs' timestamp_ms in ms). header.frame_id: the
# frame of every position below (the map frame, the node's frame_id parameter). An empty array is a
# frame without an active pair.

std_msgs/Header header
PairPrediction[] pairs
