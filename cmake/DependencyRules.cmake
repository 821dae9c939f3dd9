# Rules on how circlemetry's targets may depend on each other, shared by the build and by the test
# that proves they hold (tests/cmake/dependency_cycle).
#
# No cycles: CMake tolerates a cycle between static libraries by repeating them on the link line,
# which would let core depend on calib and calib on core without anyone noticing. A global
# property (not a variable) turns it into a configure error.
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)

# Layering: circlemetry_forbid_link(A B) fails the configure step when target A reaches target B
# through its link libraries, directly or through any target between them. A static library's
# needs are only found at the final link, so without this nothing would notice metrology picking up
# calib again through a convenience include. Call it after both targets' links are declared.
function(circlemetry_link_closure target out_var)
  set(seen "")
  set(queue ${target})
  while(queue)
    list(POP_FRONT queue t)
    if(NOT TARGET ${t} OR t IN_LIST seen)
      continue()
    endif()
    list(APPEND seen ${t})
    get_target_property(aliased ${t} ALIASED_TARGET)
    if(aliased)
      list(APPEND queue ${aliased})
      continue()
    endif()
    foreach(property LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
      get_target_property(deps ${t} ${property})
      if(deps)
        foreach(dep ${deps})
          # $<LINK_ONLY:x> is how a static library's PRIVATE links reach its users.
          string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" dep "${dep}")
          list(APPEND queue ${dep})
        endforeach()
      endif()
    endforeach()
  endwhile()
  set(${out_var} ${seen} PARENT_SCOPE)
endfunction()

function(circlemetry_forbid_link target forbidden)
  circlemetry_link_closure(${target} closure)
  if(forbidden IN_LIST closure)
    message(FATAL_ERROR "layering rule broken: ${target} must not link ${forbidden}, but its link "
                        "closure holds it (${closure})")
  endif()
endfunction()
