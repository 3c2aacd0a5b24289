cmake_minimum_required(VERSION 3.18)
project(whvs VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# -march=native is not used: binaries must run on any x86-64 machine of the project.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")

option(WHVS_BUILD_TESTS "Build the GoogleTest suites" ON)
option(WHVS_BUILD_BENCH "Build the benchmarks in bench/" ON)

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
pkg_check_modules(NETCDF REQUIRED IMPORTED_TARGET netcdf)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG QUIET)
# MPI frame parallelism for `whvs reconstruct` (core/parallel.h): on when an MPI is found
# (Debian: libopenmpi-dev), off otherwise; the binary runs without mpirun either way.
find_package(MPI COMPONENTS CXX QUIET)
option(WHVS_WITH_MPI "Build with MPI (mpirun -n P whvs reconstruct ...)" ${MPI_CXX_FOUND})
if(WHVS_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "WHVS_WITH_MPI=ON but no MPI found (Debian: apt-get install libopenmpi-dev openmpi-bin)")
endif()
message(STATUS "WHVS: MPI ${WHVS_WITH_MPI}")
if(WHVS_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()

configure_file(src/whvs/core/version.h.in ${CMAKE_BINARY_DIR}/generated/whvs/core/version.h)

# whvs_library(NAME SOURCES ... DEPS ...): one static library per module (whvs_NAME).
function(whvs_library name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS" ${ARGN})
  add_library(whvs_${name} STATIC ${A_SOURCES})
  target_include_directories(whvs_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(whvs_${name} PUBLIC ${A_DEPS})
  target_compile_options(whvs_${name} PRIVATE -Wall -Wextra)
  set_target_properties(whvs_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# whvs_test(NAME SOURCE DEPS ...): a GoogleTest executable registered with ctest.
function(whvs_test name source)
  if(NOT WHVS_BUILD_TESTS)
    return()
  endif()
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    WHVS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    WHVS_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 600)
endfunction()

# Lower layers first; a module only links modules listed before it.
add_subdirectory(src/whvs/core)
add_subdirectory(src/whvs/camera)
add_subdirectory(src/whvs/io)
add_subdirectory(src/whvs/waves)
add_subdirectory(src/whvs/synth)
add_subdirectory(src/whvs/hydro)
add_subdirectory(src/whvs/stereo)
add_subdirectory(src/whvs/geometry)
add_subdirectory(src/whvs/eval)
add_subdirectory(src/whvs/pipeline)
add_subdirectory(apps/whvs)
if(WHVS_BUILD_BENCH)
  add_subdirectory(bench)
endif()
