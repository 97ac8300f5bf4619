# tools: the spinaxis command (thin CLI11 glue over estimator/).
file(GLOB SPINAXIS_TOOLS_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
add_executable(spinaxis ${SPINAXIS_TOOLS_SOURCES})
target_link_libraries(spinaxis PRIVATE spinaxis_estimator CLI11::CLI11)
target_compile_definitions(spinaxis PRIVATE SPINAXIS_VERSION="${PROJECT_VERSION}")
