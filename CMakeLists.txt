cmake_minimum_required(VERSION 3.25)
project(liwo VERSION 0.1.0 DESCRIPTION "LiDAR-inertial-wheel odometry daemon" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LIWO_WERROR "Treat warnings as errors (on in CI)" OFF)
option(LIWO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LIWO_BUILD_BENCHMARKS "Build Google Benchmark targets" ON)
option(LIWO_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
set(LIWO_SANITIZE "" CACHE STRING "Sanitizers: empty, 'address,undefined' or 'thread'")

include(GNUInstallDirs)
include(cmake/LiwoHelpers.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(CycloneDDS 0.10 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # JSON reports of the tools
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(PCAP REQUIRED IMPORTED_TARGET libpcap)
find_path(READERWRITERQUEUE_INCLUDE_DIR readerwriterqueue/readerwriterqueue.h REQUIRED)
if(LIWO_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(LIWO_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Real recorded data lives beside the checkout (../shared/data); tests read it from there.
set(LIWO_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder of the shared real recordings")

# Layers, lowest first (which may use which: README "Architecture", checked by the test layering.check).
add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(config)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(systemd)
if(LIWO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Downstream projects: find_package(liwo) gives liwo::liwo_core and liwo::liwo_drivers.
include(CMakePackageConfigHelpers)
install(EXPORT liwoTargets NAMESPACE liwo:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liwo)
configure_package_config_file(cmake/liwoConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/liwoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liwo)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/liwoConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/liwoConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/liwoConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liwo)
