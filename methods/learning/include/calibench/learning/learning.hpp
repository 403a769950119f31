#pragma once
// Everything of the shared learning layer in one include.
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/checkpoint.hpp"
#include "calibench/learning/device.hpp"
#include "calibench/learning/ladder.hpp"
#include "calibench/learning/learned_method.hpp"
#include "calibench/learning/net.hpp"
#include "calibench/learning/options.hpp"
#include "calibench/learning/preprocess.hpp"
#include "calibench/learning/pretrained.hpp"
#include "calibench/learning/resnet.hpp"
#include "calibench/learning/trainer.hpp"
#include "calibench/learning/training_data.hpp"
