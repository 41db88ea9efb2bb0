# host_sim/: SUNDIALS and the command line (the simulator is added here).
