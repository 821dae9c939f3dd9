# Rules on how circlemetry's targets may depend on each other, shared by the build and by the test
# that proves they hold (tests/cmake/dependency_cycle).
#
# No cycles: CMake tolerates a cycle between static libraries by repeating them on the link line,
# which would let core depend on calib and calib on core without anyone noticing. A global
# property (not a variable) turns it into a configure error.
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)
