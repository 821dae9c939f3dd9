# Two static libraries that need each other: with cmake/DependencyRules.cmake included, configuring
# this project must fail with CMake's cycle error (the ctest "build/dependency_cycle_is_an_error"
# expects it).
cmake_minimum_required(VERSION 3.18)
project(dependency_cycle LANGUAGES CXX)
include(${CMAKE_CURRENT_LIST_DIR}/../../../cmake/DependencyRules.cmake)
file(WRITE ${CMAKE_BINARY_DIR}/a.cc "int a() { return 1; }\n")
file(WRITE ${CMAKE_BINARY_DIR}/b.cc "int b() { return 2; }\n")
add_library(a STATIC ${CMAKE_BINARY_DIR}/a.cc)
add_library(b STATIC ${CMAKE_BINARY_DIR}/b.cc)
target_link_libraries(a PUBLIC b)
target_link_libraries(b PUBLIC a)
