cmake_minimum_required(VERSION 3.25)
project(seamtrack VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

# Executables land in build/bin/ whatever the preset's binary dir is.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(SEAMTRACK_SANITIZE "address,undefined | thread | empty" "")
add_compile_options(-Wall -Wextra -Wpedantic)
# The release preset (CI's build) turns this on: the project's code builds warning-free.
option(SEAMTRACK_WERROR "compiler warnings are errors" OFF)
if(SEAMTRACK_WERROR)
  add_compile_options(-Werror)
endif()
if(SEAMTRACK_SANITIZE)
  add_compile_options(-fsanitize=${SEAMTRACK_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${SEAMTRACK_SANITIZE})
endif()

find_package(PkgConfig REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)

enable_testing()
include(GoogleTest)

add_subdirectory(clock)
add_subdirectory(vision)
# The engine's stage timing reads an injected clock (vision::StageClock).
target_link_libraries(seamtrack_vision PUBLIC seamtrack_clock)
add_subdirectory(sim)
add_subdirectory(dataset)
add_subdirectory(service)
add_subdirectory(tools)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/protocol/CMakeLists.txt)
  add_subdirectory(protocol)
endif()
add_subdirectory(tests)
add_subdirectory(bench)

# The Debian package: install rules and CPack DEB (scripts/package.sh).
include(packaging/debian.cmake)
