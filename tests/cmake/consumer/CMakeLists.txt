# A program outside the tree that uses an installed circlemetry the way a C++ user would; built and
# run by tests/cmake/consumer_test.cmake (ctest "build/installed_package_is_usable").
cmake_minimum_required(VERSION 3.18)
project(circlemetry_consumer LANGUAGES CXX)
find_package(circlemetry CONFIG REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE circlemetry::metrology)

# The installed package keeps the layers: metrology reaches core, never calib.
get_target_property(metrology_links circlemetry::metrology INTERFACE_LINK_LIBRARIES)
if(NOT "circlemetry::core" IN_LIST metrology_links)
  message(FATAL_ERROR "installed circlemetry::metrology does not link circlemetry::core: ${metrology_links}")
endif()
foreach(link ${metrology_links})
  if(link MATCHES "circlemetry::calib")
    message(FATAL_ERROR "installed circlemetry::metrology links calib: ${metrology_links}")
  endif()
endforeach()
