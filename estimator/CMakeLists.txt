# estimator: pipelines (flight bundles and configs, preprocessing, solve, outputs, simulation).
file(GLOB SPINAXIS_ESTIMATOR_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
add_library(spinaxis_estimator ${SPINAXIS_ESTIMATOR_SOURCES})
target_link_libraries(spinaxis_estimator PUBLIC spinaxis_problems spinaxis_models yaml-cpp)
target_compile_definitions(spinaxis_estimator PRIVATE SPINAXIS_VERSION="${PROJECT_VERSION}")
