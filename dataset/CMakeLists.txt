# dataset/: the seam dataset format (tests/data/datasets/FORMAT.md), read and
# written: meta.json, truth and prediction CSVs, plate truth, frames. Used by
# the file source, the evaluation tools and the tests.
file(GLOB DATASET_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(seamtrack_dataset STATIC ${DATASET_SOURCES})
target_include_directories(seamtrack_dataset PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_dataset PUBLIC seamtrack_vision opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
