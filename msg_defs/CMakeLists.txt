cmake_minimum_required(VERSION 3.8)
project(rths_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Step.msg"
  "msg/StepDone.msg"
  "msg/BodyState.msg"
  "msg/FairleadState.msg"
  "msg/FairleadForce.msg"
  "msg/ForceCommand.msg"
  "msg/ActuatorState.msg"
  "msg/BodyWrench.msg"
  "msg/RunEvent.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
