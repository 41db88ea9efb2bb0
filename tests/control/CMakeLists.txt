# The law's claims checked independently: the linearizing coordinates against
# AD Lie derivatives of the model (tests/support), the closed loop is a chain
# of integrators, the paper's saturation boundary by an in-test RK4, the safe
# outputs, pole placement against Eigen, and the velocity filter against the
# Butterworth design.
ballwheel_add_test(control_linearizing_law_test SOURCES linearizing_law_test.cpp
  LIBS ballwheel::control_design)
ballwheel_add_test(control_pole_placement_test SOURCES pole_placement_test.cpp
  LIBS ballwheel::control_design)
ballwheel_add_test(control_velocity_estimator_test SOURCES velocity_estimator_test.cpp
  LIBS ballwheel::control)
