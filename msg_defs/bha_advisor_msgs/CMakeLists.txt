cmake_minimum_required(VERSION 3.8)
project(bha_advisor_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/WeightOnBit.msg"
  "msg/SteeringCommand.msg"
  "msg/SurveyStation.msg"
  "msg/ContinuousInclination.msg"
  "msg/Advisory.msg"
  "msg/CalibrationState.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
