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
# The selectable laws (issue 13): law (b)'s gain against Ackermann, (a) and
# (b) near the top, every kind's safe outputs, tracking by the error; LQR
# against Newton-Kleinman and closed forms; the flat reference against AD and
# the model; the feasibility check against an independent evaluation.
ballwheel_add_test(control_laws_test SOURCES laws_test.cpp
  LIBS ballwheel::control_design)
ballwheel_add_test(control_lqr_test SOURCES lqr_test.cpp
  LIBS ballwheel::control_design ballwheel::firmware)
ballwheel_add_test(control_flat_reference_test SOURCES flat_reference_test.cpp
  LIBS ballwheel::control)
