ballwheel_add_test(firmware_loop_test
  SOURCES control_loop_test.cpp
  LIBS ballwheel::firmware)

# Each law through the loop, the law changed only while not balancing, the
# supervisor for each law, the reference's clock (issue 13).
ballwheel_add_test(firmware_law_selection_test
  SOURCES law_selection_test.cpp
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
