#include "service/eval/dataset.hpp"
