cmake_minimum_required(VERSION 3.16)
project(rpp_anchor CXX)

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

find_package(ament_cmake REQUIRED)
find_package(rclcpp REQUIRED)
find_package(sensor_msgs REQUIRED)

add_executable(rpp_anchor src/rpp_anchor.cpp)
target_link_libraries(rpp_anchor rclcpp::rclcpp ${sensor_msgs_TARGETS})

install(TARGETS rpp_anchor DESTINATION lib/${PROJECT_NAME})

ament_package()
