# Reference methods: `identity` (returns T_init) and `perturbed-oracle` (returns T_gt disturbed
# by a known error distribution), the baselines that let the validator check itself.
calibench_module(reference
  SOURCES src/identity.cpp src/perturbed_oracle.cpp src/reference.cpp
  PUBLIC_LIBS calibench::methods
  PRIVATE_LIBS fmt::fmt)
