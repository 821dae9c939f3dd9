# A library that reaches a forbidden one through a third: with circlemetry_forbid_link from
# cmake/DependencyRules.cmake, configuring this project must fail (the ctest
# "build/layering_rule_is_an_error" expects the message).
cmake_minimum_required(VERSION 3.18)
project(forbidden_link LANGUAGES CXX)
include(${CMAKE_CURRENT_LIST_DIR}/../../../cmake/DependencyRules.cmake)
file(WRITE ${CMAKE_BINARY_DIR}/low.cc "int low() { return 1; }\n")
file(WRITE ${CMAKE_BINARY_DIR}/mid.cc "int mid() { return 2; }\n")
file(WRITE ${CMAKE_BINARY_DIR}/top.cc "int top() { return 3; }\n")
add_library(low STATIC ${CMAKE_BINARY_DIR}/low.cc)
add_library(mid STATIC ${CMAKE_BINARY_DIR}/mid.cc)
add_library(top STATIC ${CMAKE_BINARY_DIR}/top.cc)
target_link_libraries(mid PRIVATE low)
target_link_libraries(top PUBLIC mid)
circlemetry_forbid_link(top low)
