cmake_minimum_required(VERSION 3.8)
project(rpp_msgs)

if(CMAKE_COMPILER_IS_GNUCXX OR CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_compile_options(-Wall -Wextra -Wpedantic)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# Only msg/ is an interface of this package; ros2_std/ holds vendored copies of the
# standard definitions for reference and tests, and is not built.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FuzzyPdState.msg"
  "msg/AdaptiveState.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()
