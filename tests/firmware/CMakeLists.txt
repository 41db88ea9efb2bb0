ballwheel_add_test(firmware_loop_test
  SOURCES control_loop_test.cpp
  LIBS ballwheel::firmware)

ballwheel_add_test(firmware_link_test
  SOURCES link_test.cpp
  LIBS ballwheel::link)

ballwheel_add_test(firmware_parameters_test
  SOURCES parameters_test.cpp
  LIBS ballwheel::firmware)

ballwheel_add_test(firmware_parameter_store_test
  SOURCES parameter_store_test.cpp
  LIBS ballwheel::firmware ballwheel::hal_host)

ballwheel_add_test(firmware_application_test
  SOURCES application_test.cpp
  LIBS ballwheel::app ballwheel::hal_host)

ballwheel_add_test(firmware_reconfigure_test
  SOURCES reconfigure_test.cpp
  LIBS ballwheel::firmware)

# The dependency arrows of firmware/CMakeLists.txt, checked on the sources.
add_test(NAME firmware.dependencies_point_one_way
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/dependencies.cmake)
