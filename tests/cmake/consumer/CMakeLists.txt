# A program outside the tree that uses an installed circlemetry the way a C++ user would; built and
# run by tests/cmake/consumer_test.cmake (ctest "build/installed_package_is_usable").
cmake_minimum_required(VERSION 3.18)
project(circlemetry_consumer LANGUAGES CXX)
find_package(circlemetry CONFIG REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE circlemetry::metrology)
