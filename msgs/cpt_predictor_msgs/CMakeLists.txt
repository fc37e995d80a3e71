cmake_minimum_required(VERSION 3.14)
project(cpt_predictor_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PredictedMode.msg"
  "msg/PairPrediction.msg"
  "msg/PairPredictionArray.msg"
  DEPENDENCIES std_msgs
)

ament_package()
