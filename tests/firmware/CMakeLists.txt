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

ballwheel_add_test(firmware_reconfigure_test
  SOURCES reconfigure_test.cpp
  LIBS ballwheel::firmware)
