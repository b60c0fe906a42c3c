# Numeric libraries (no dependency on graph/) and their thin operator wrappers.
foreach(domain env nn rl curriculum metrics policy ppo qmix gacrl)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${domain}/CMakeLists.txt")
    add_subdirectory(${domain})
  endif()
endforeach()
