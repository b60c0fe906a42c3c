# Tests mirror the source tree; each folder is added when it exists.
foreach(part base graph operators plugins pipelines learning tools bench)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt")
    add_subdirectory(${part})
  endif()
endforeach()
