# The model's claims (Ho, Tu, Lin (14)-(24)) checked independently: identities
# to rounding, the physics of (14)-(17), and feedback linearizability by
# automatic differentiation of the model's own templates (tests/support).
ballwheel_add_test(model_coefficients_test SOURCES coefficients_test.cpp LIBS ballwheel::model)
ballwheel_add_test(model_plant_forms_test SOURCES plant_forms_test.cpp LIBS ballwheel::model)
# Eigen (host only) for det G and the span check.
ballwheel_add_test(model_linearizability_test SOURCES linearizability_test.cpp
  LIBS ballwheel::model Eigen3::Eigen)
ballwheel_add_test(model_rig_test SOURCES rig_test.cpp LIBS ballwheel::model)
