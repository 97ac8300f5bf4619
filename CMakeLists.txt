# spinaxis: attitude of spinning sounding rockets from magnetometer and lunar-sensor telemetry.
cmake_minimum_required(VERSION 3.25)
project(spinaxis VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPINAXIS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SPINAXIS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SPINAXIS_BUILD_BENCH "Build the benchmarks in bench/" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
if(SPINAXIS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Debian 12 packages (tools/setup.sh installs them).
list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(GeographicLib REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)

# Data shipped inside the repository (IGRF coefficients, calibration tables, the embedded flight).
set(SPINAXIS_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(SPINAXIS_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

add_subdirectory(models)
add_subdirectory(problems)
add_subdirectory(estimator)
add_subdirectory(tools)

if(SPINAXIS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(SPINAXIS_BUILD_BENCH AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt")
  add_subdirectory(bench)
endif()
