cmake_minimum_required(VERSION 3.8)
project(peakforce_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ObstacleBox.msg"
  "msg/BaseWrenchProfile.msg"
  "msg/CMViaConstraint.msg"
  "msg/PlanExecution.msg"
  "srv/PlanManeuver.srv"
  "action/PlanAndExecute.action"
  DEPENDENCIES action_msgs builtin_interfaces std_msgs geometry_msgs sensor_msgs trajectory_msgs
)

# PlanManeuver responses and BaseWrenchProfile messages to Python with their samples built in bulk
# (src/response_conversion.c, python/response_conversion.py): peakforce_interfaces.srv and .msg install
# the converters on import (a line appended to their generated __init__.py once installed).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
python3_add_library(${PROJECT_NAME}_response_conversion MODULE src/response_conversion.c)
set_target_properties(${PROJECT_NAME}_response_conversion PROPERTIES OUTPUT_NAME _response_conversion)
target_link_libraries(${PROJECT_NAME}_response_conversion PRIVATE ${PROJECT_NAME}__rosidl_generator_c)
add_dependencies(${PROJECT_NAME}_response_conversion ${PROJECT_NAME})
install(TARGETS ${PROJECT_NAME}_response_conversion DESTINATION "${PYTHON_INSTALL_DIR}/${PROJECT_NAME}")
install(FILES python/response_conversion.py DESTINATION "${PYTHON_INSTALL_DIR}/${PROJECT_NAME}")
foreach(_subpackage srv msg)
  install(CODE "
    set(_file \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${PYTHON_INSTALL_DIR}/${PROJECT_NAME}/${_subpackage}/__init__.py\")
    file(READ \"\${_file}\" _text)
    string(FIND \"\${_text}\" \"response_conversion\" _found)
    if(_found EQUAL -1)
      file(APPEND \"\${_file}\" \"from peakforce_interfaces import response_conversion as _response_conversion  # noqa: E402\\n_response_conversion.install()\\n\")
    endif()
  ")
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
