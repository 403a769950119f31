# The learning layer with two small test architectures (learning_fixtures.hpp): preprocessing,
# training, networks at work; and the torch.save reader.
calibench_test(test_learning SOURCES test_preprocess.cpp test_training.cpp test_networks.cpp
  test_torch_file.cpp LIBS calibench::learning LABELS threads)
