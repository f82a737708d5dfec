# clock/: the injectable monotonic clock (header-only, no dependencies), below
# every other layer: protocol/, vision/ (stage timing) and service/ use it.
add_library(seamtrack_clock INTERFACE)
target_include_directories(seamtrack_clock INTERFACE ${PROJECT_SOURCE_DIR})
