# models: physics and sensors (frames, time, field, Moon, trajectory, kinematics, sensor models).
# Knows nothing of Ceres problems. Every .cc here is part of the library.
file(GLOB SPINAXIS_MODELS_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
add_library(spinaxis_models ${SPINAXIS_MODELS_SOURCES})
target_include_directories(spinaxis_models PUBLIC ${SPINAXIS_SOURCE_DIR}
                                                  ${GeographicLib_INCLUDE_DIRS})
target_link_libraries(spinaxis_models PUBLIC Eigen3::Eigen ${GeographicLib_LIBRARIES} PkgConfig::ERFA)
target_compile_definitions(spinaxis_models PUBLIC SPINAXIS_DATA_DIR="${SPINAXIS_DATA_DIR}")
