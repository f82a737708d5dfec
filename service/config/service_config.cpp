// Placeholder until the configuration loader lands.
#include "service/config/service_config.hpp"
