# LCCNet on the shared learning layer.
calibench_module(lccnet
  SOURCES src/lccnet.cpp src/register.cpp
  PUBLIC_LIBS calibench::learning
  PRIVATE_LIBS)
